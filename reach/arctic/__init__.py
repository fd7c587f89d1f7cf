"""ARCTIC (Fan et al. 2023): a reader of its on-disk layout (:mod:`reach.arctic.reader`) and
REACH-Net's zero-shot evaluation on it (:mod:`reach.arctic.zero_shot`)."""
