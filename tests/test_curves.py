"""Training curves in dvclive's layout."""

import json

from reach.curves import Curves


def test_curves_write_dvclive_tsv_and_summary(tmp_path):
    c = Curves(tmp_path / "run")
    c(0, {"step": 0, "loss": 2.0, "note": "x"})
    c(10, {"step": 10, "loss": 1.0, "seg": 0.5})
    c.close()
    assert (tmp_path / "run" / "plots" / "metrics" / "loss.tsv").read_text() == "step\tloss\n0\t2.0\n10\t1.0\n"
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == {"loss": 1.0, "seg": 0.5}
