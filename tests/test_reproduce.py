"""`jaxarm reproduce` reports honestly: the paper's path at any horizon, case 2 under both
readings, Table 3 with its seed spread, divergence flagged and in the exit code."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja
from jaxarm.cli import main


def test_a_short_horizon_runs_the_first_part_of_the_papers_path(arm):
    short = ja.make_reference(arm, ja.SimConfig(horizon=20.0))
    longer = ja.make_reference(arm, ja.SimConfig(horizon=40.0))
    assert ja.SimConfig().path_duration == ja.SimConfig(horizon=20.0).path_duration == 1000.0
    n = short.time.shape[0]
    np.testing.assert_array_equal(short.time, longer.time[:n])
    np.testing.assert_allclose(short.position, longer.position[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(short.q, longer.q[:n], rtol=0, atol=1e-9)
    squeezed = ja.make_reference(arm, ja.SimConfig(horizon=20.0, path_duration=None))
    assert np.abs(np.asarray(squeezed.position[-1] - short.position[-1])).max() > 1.0


@pytest.mark.parametrize("reading", ["integral", "literal"])
def test_case_2_surface_readings_at_t_0(arm, reading):
    # s = θ̇_e + C₁∫θ_e + C₂(∫θ̇_e or θ_e) − f_s with f_s(0) = θ̇_e(0) + c₀θ_e(0), at rest:
    # s(0) = −c₀θ_e(0) (integral reading) or (C₂ − c₀)θ_e(0) (Eq. (36) as printed).
    reference = ja.make_reference(arm, ja.SimConfig(horizon=1.0))
    case = ja.paper_case(2, pid_surface=reading)
    case = case._replace(initial_offset=jnp.asarray([0.03, -0.02, 0.01]))
    state = ja.initial_state(arm, case, reference)
    error0 = state.q - reference.q[0]
    assert float(jnp.abs(error0).min()) > 1e-4  # every joint starts off the path
    g = case.gains
    fs0 = state.qd - reference.qd[0] + g.c0 * error0
    desired = (reference.q[0], reference.qd[0], reference.qdd[0])
    s0 = ja.surface(case, None, state, 0.0, desired, fs0).s
    expected = (g.c2 - g.c0) * error0 if reading == "literal" else -g.c0 * error0
    np.testing.assert_allclose(s0, expected, rtol=1e-12, atol=1e-15)


def test_literal_reading_is_case_2s_only():
    with pytest.raises(ValueError, match="case 2"):
        ja.paper_case(4, pid_surface="literal")
    with pytest.raises(ValueError, match="pid_surface"):
        ja.paper_case(2, pid_surface="printed")


def test_reproduce_reports_both_readings_the_seed_spread_and_divergence(tmp_path, capsys):
    out = tmp_path / "rep"
    (out).mkdir()
    (out / "case3_force.png").write_bytes(b"an earlier run's figure")
    (out / "notes.txt").write_text("mine")
    mine = ("case_study.png", "casebook_cover.png", "case1_my_photo.png")
    for name in mine:
        (out / name).write_bytes(b"a user's picture")
    # RK4 at 0.05 s is past the stability limit: case 4 diverges, case 2 too; 1 s is enough.
    code = main(["reproduce", "--cases", "2,4", "--horizon", "1", "--integrator", "rk4",
                 "--step", "0.05",
                 "--seeds", "2", "--no-figures", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 3 and "diverged" in err and "Traceback" not in err
    # a file of an earlier run that this one does not write is left, and named
    assert (out / "case3_force.png").read_bytes() == b"an earlier run's figure"
    assert "1 file(s) of an earlier run, which this one does not write" in err
    assert "case3_force.png" in err
    assert (out / "notes.txt").read_text() == "mine"  # and nothing else touched
    for name in mine:
        assert (out / name).read_bytes() == b"a user's picture", name
    hidden = [p.name for p in out.iterdir() if p.name.startswith(".") and p.name != ".lock"]
    assert not hidden  # written in a hidden folder, moved into place, the folder removed
    lines = (out / "table3.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = {
        line.split(",")[0]: dict(zip(header, line.split(","), strict=True)) for line in lines[1:]
    }
    assert set(rows) == {"2", "2-literal", "4"}
    assert rows["4"]["diverged"] == "1" and rows["4"]["seeds"] == "2"
    findings = (out / "findings.md").read_text()
    assert "not evaluated: case 4 diverged at t = " in findings
    assert "nan" not in findings


def test_a_divergence_on_another_seed_is_flagged_and_left_out_of_the_claims():
    """Seed 1 of case 4 diverged, the documented seed 0 did not: the row says how many
    seeds diverged, the claims on case 4 are decided on the other seeds and say so."""
    seeds = (0, 1, 2)
    labels = (2, 3, 4, 5)
    e_t = {2: 0.009, 3: 0.008, 4: 0.007, 5: 0.0071}

    def metrics(label, diverged):
        n = len(seeds)
        values = {f: np.full(n, e_t[label]) for f in ja.sim.Metrics._fields}
        values["e_f"] = np.full(n, 5.0 if label == 5 else 4.0)
        values["diverged"] = np.asarray(diverged)
        values["integration_limit"] = np.zeros(n, bool)
        return ja.sim.Metrics(**values)

    seed_metrics = {lab: metrics(lab, [False, lab == 4, False]) for lab in labels}
    first = lambda m: ja.sim.Metrics(*(np.asarray(x)[0] for x in m))
    record = ja.sim.Records(*(np.zeros((3, 3)) for _ in ja.sim.Records._fields))
    runs = ja.paper.CaseRuns(
        records={lab: record for lab in labels},
        metrics={lab: first(m) for lab, m in seed_metrics.items()},
        seed_metrics=seed_metrics, seeds=seeds, tuned={lab: False for lab in labels},
    )  # fmt: skip
    rows = ja.paper.table_rows(runs, ja.SimConfig(horizon=1.0))
    row4 = next(r for r in rows if r["case"] == 4)
    assert not row4["diverged"] and row4["seeds_diverged"] == 1
    notes = ja.paper.findings(rows, runs)
    order = next(n for n in notes if n.startswith("E_t case 2 > case 3 > case 4"))
    assert "holds (2 of 2 seeds; 1 seed(s) not evaluated: a case diverged there" in order
    within = next(n for n in notes if n.startswith("case 5 within 10 %"))
    assert "(2 of 2 seeds; 1 seed(s) not evaluated" in within


def test_an_interrupted_rerun_leaves_the_earlier_results_as_they_were(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    out.mkdir()
    from jaxarm.paper._reproduce import TABLES

    earlier = {name: f"earlier {name}".encode() for name in TABLES}
    for name, data in earlier.items():
        (out / name).write_bytes(data)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("jaxarm.paper._reproduce.run_cases", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ja.paper.reproduce([4], str(out), ja.SimConfig(horizon=1.0), seeds=1)
    left = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".lock"}
    assert left == earlier  # and nothing else


def test_a_fixed_step_divergence_is_confirmed_at_a_quarter_step(tmp_path, capsys):
    """K_r = 45 at RK4 0.025 s: case 4 diverges within 2 s, and tracks at 0.00625 s. As in a
    sweep, the run is at the integration limit (the integrator's failure), not diverged."""
    gains = tmp_path / "gains.json"
    gains.write_text('{"controller": 4, "gains": {"k_r": 45.0}}')
    out = tmp_path / "rep"
    code = main(["reproduce", "--cases", "4", "--horizon", "2", "--integrator", "rk4",
                 "--step", "0.025", "--seeds", "1", "--no-figures", "--gains", str(gains),
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0 and "case(s) 4 at the integration limit" in err, err
    table = (out / "table3.md").read_text()
    assert "re-run at 0.00625 s" in table and "1 of 1 seeds at the integration limit" in table
    row = (out / "table3.csv").read_text().splitlines()[1].split(",")
    assert row[0] == "4" and row[6] == "0"  # not diverged
    records = np.load(out / "records.npz")  # the finer run's records: it tracks
    error = np.linalg.norm(records["case4_position"] - records["case4_desired"], axis=1)
    assert np.isfinite(error).all() and error.max() < 1.0
