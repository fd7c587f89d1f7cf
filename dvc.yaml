stages:
  synth:
    cmd: reach synth --captures pipeline/captures --truth pipeline/truth --stats reports/twin_stats.json --figure reports/figures/twin.png
    deps:
      - reach/synth
      - reach/render
      - reach/body
      - reach/geometry
      - reach/io
    params:
      - base.seed
      - synth
    outs:
      - pipeline/captures
      - pipeline/truth
      - reports/figures/twin.png:
          cache: false
    metrics:
      - reports/twin_stats.json:
          cache: false
  synth_arctic:
    cmd: reach synth-arctic --out pipeline/arctic
    deps:
      - reach/synth
      - reach/render
      - reach/body
      - reach/geometry
      - reach/io
    params:
      - base.seed
      - synth_arctic
    outs:
      - pipeline/arctic
