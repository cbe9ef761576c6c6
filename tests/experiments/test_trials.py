"""Trial tables: parsing, one-line errors naming the row, and the factorial maker."""

import itertools

import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.experiments.trials import make_trials, parse_factor, parse_table, rows_to_csv

HEAD = "trial_id,preset,azimuth_deg,elevation_deg,distance_m"


def table(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_object_rows_parse_with_defaults(tmp_path):
    p = table(tmp_path, HEAD + ",set.encoder.max_distance_m,meta.cond\n"
                               "a1,visual-system,-10,5,1.5,4,near\n"
                               "a2,visual-system,10,-5,2,,far\n")
    a, b = parse_table(p)
    assert (a.kind, a.azimuth_deg, a.elevation_deg, a.distance_m) == ("object", -10.0, 5.0, 1.5)
    assert a.duration_s == 1.0 and a.ramp_ms == 10.0 and a.fps == 15.0
    assert a.overrides == ("encoder.max_distance_m=4",) and b.overrides == ()
    assert dict(a.meta) == {"cond": "near"}
    assert a.row == 1 and b.row == 2


def test_object_angles_default_to_the_optical_axis(tmp_path):
    (t,) = parse_table(table(tmp_path, "trial_id,preset,distance_m\na,visual-system,2\n"))
    assert (t.kind, t.azimuth_deg, t.elevation_deg) == ("object", 0.0, 0.0)


def test_file_stimuli_resolve_relative_to_the_table(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "s.toml").write_text("[scene]\nname='x'\n")
    p = table(tmp_path, "trial_id,preset,scene,duration_s\nx,visual-system,sub/s.toml,2\n")
    (t,) = parse_table(p)
    assert t.kind == "scene" and t.scene == str((tmp_path / "sub" / "s.toml").resolve()) and t.duration_s == 2.0


def test_stereo_rows_are_accepted(tmp_path):
    for n in ("l.png", "r.png", "c.json"):
        (tmp_path / n).write_bytes(b"x")
    (t,) = parse_table(table(tmp_path, "trial_id,preset,left,right,calib\ns,visual-system,l.png,r.png,c.json\n"))
    assert t.kind == "stereo" and t.left.endswith("l.png") and t.calib.endswith("c.json")


@pytest.mark.parametrize("text, fragment", [
    ("trial_id,azimuth_deg\na,1\n", "missing column 'preset'"),
    ("trial_id,preset,colour\na,visual-system,red\n", "unknown column 'colour'"),
    (HEAD + "\na,visual-system,1,2,abc\n", "row 1 (trial a): distance_m = 'abc' is not a number"),
    (HEAD + "\na,visual-system,1,2,1\nb,visual-system,1,2,-1\n", "row 2 (trial b): distance_m = '-1' is not allowed"),
    (HEAD + "\na,visual-system,1,2,nan\n", "row 1 (trial a): distance_m = 'nan'"),
    ("trial_id,preset,azimuth_deg\na,visual-system,1\n", "row 1 (trial a): an object stimulus needs distance_m"),
    (HEAD + "\na,visual-system,1,2,1\na,visual-system,1,2,1\n", "row 2: trial_id 'a' already used in row 1"),
    (HEAD + "\na b,visual-system,1,2,1\n", "trial_id = 'a b' is not allowed"),
    (HEAD + ",level_db,level_spl\na,visual-system,1,2,1,-20,60\n", "level_db or level_spl, not both"),
    (HEAD + ",duration_s,ramp_ms\na,visual-system,1,2,1,0.1,60\n", "ramp_ms = 60 is not allowed"),
    (HEAD + ",seed\na,visual-system,1,2,1,1.5\n", "seed = '1.5' is not allowed"),
    ("trial_id,preset\na,visual-system\n", "no stimulus"),
    ("trial_id,preset,grid\na,visual-system,nope.npz\n", "grid = 'nope.npz': no such file"),
    (HEAD + ",grid\na,visual-system,1,2,1,x.npz\n", "more than one stimulus"),
    ("trial_id,preset,belt_pattern,distance_m\na,varde-belt,diagonal,2\n", "belt_pattern = 'diagonal'"),
    ("trial_id,preset,left\na,visual-system,l.png\n", "a stereo pair needs both left and right"),
    ("trial_id,preset,set.audio\na,visual-system,x\n", "set.<section>.<key>"),
    ("trial_id,preset\n", "no trials"),
    ("", "empty trial table"),
    (HEAD + "\na,visual-system,1,2\n", "row 1: 4 cells, but the header has 5 columns"),
])
def test_bad_tables_fail_in_one_line_naming_the_row(tmp_path, text, fragment):
    with pytest.raises(InputError) as e:
        parse_table(table(tmp_path, text))
    msg = str(e.value)
    assert fragment in msg and "\n" not in msg and str(tmp_path / "t.csv") in msg


def test_factorial_blocked_is_complete_and_in_order():
    header, rows = make_trials([("distance_m", ["0.3", "1", "2", "3"]), ("azimuth_deg", ["-30", "0", "30"])],
                               reps=5, seed=7)
    assert len(rows) == 60 and header[:2] == ["trial_id", "preset"]
    assert [r["trial_id"] for r in rows[:2]] == ["t001", "t002"]
    for rep in range(5):
        block = rows[rep * 12:(rep + 1) * 12]
        assert [(r["distance_m"], r["azimuth_deg"]) for r in block] == \
            list(itertools.product(["0.3", "1", "2", "3"], ["-30", "0", "30"]))
        assert {r["meta.rep"] for r in block} == {str(rep + 1)}
    assert len({r["seed"] for r in rows}) == 60


def test_shuffle_is_seeded_and_keeps_every_cell_reps_times():
    f = [("distance_m", ["0.3", "1", "2", "3"]), ("azimuth_deg", ["-30", "0", "30"])]
    _, a = make_trials(f, reps=5, seed=7, order="shuffled")
    _, b = make_trials(f, reps=5, seed=7, order="shuffled")
    _, c = make_trials(f, reps=5, seed=8, order="shuffled")
    key = lambda rows: [(r["distance_m"], r["azimuth_deg"]) for r in rows]
    assert key(a) == key(b) and key(a) != key(c)
    assert sorted(key(a)) == sorted(list(itertools.product(["0.3", "1", "2", "3"], ["-30", "0", "30"])) * 5)


def test_shuffled_blocks_keep_each_repetition_complete():
    f = [("azimuth_deg", ["-30", "-10", "10", "30"])]
    _, rows = make_trials(f, reps=3, seed=1, order="shuffled-blocks")
    for rep in range(3):
        block = rows[rep * 4:(rep + 1) * 4]
        assert sorted(r["azimuth_deg"] for r in block) == sorted(["-30", "-10", "10", "30"])
    assert [r["azimuth_deg"] for r in rows[:4]] != ["-30", "-10", "10", "30"] or \
        [r["azimuth_deg"] for r in rows[4:8]] != ["-30", "-10", "10", "30"]


def test_made_tables_parse(tmp_path):
    header, rows = make_trials([("distance_m", ["0.3", "3"])], constants=[("azimuth_deg", "0"), ("elevation_deg", "0")],
                               reps=2, seed=3, order="shuffled")
    p = table(tmp_path, rows_to_csv(header, rows))
    trials = parse_table(p)
    assert len(trials) == 4 and {t.distance_m for t in trials} == {0.3, 3.0}


@pytest.mark.parametrize("text", ["distance_m", "distance_m=", "colour=red,blue", "distance_m=1,1", "trial_id=a,b"])
def test_bad_factors(text):
    with pytest.raises(ParameterError):
        parse_factor(text)


@pytest.mark.parametrize("kw", [{"seed": -1}, {"reps": 0}, {"prefix": "a b"}, {"order": "random"}])
def test_bad_maker_arguments(kw):
    with pytest.raises(ParameterError):
        make_trials([("distance_m", ["1", "2"])], **kw)


def test_participants_get_their_own_order_and_the_same_one_twice():
    from sonify.experiments.trials import participant_seed

    f = [("distance_m", ["0.3", "1", "2", "3"]), ("azimuth_deg", ["-30", "0", "30"])]
    key = lambda rows: [(r["distance_m"], r["azimuth_deg"], r["meta.rep"]) for r in rows]
    make = lambda pid, order="shuffled": make_trials(f, reps=2, seed=7, order=order, participant=pid)[1]
    p1, p2, p1_again = make("P01"), make("P02"), make("P01")
    assert key(p1) != key(p2) and key(p1) == key(p1_again)
    assert sorted(key(p1)) == sorted(key(p2))  # the same trials, another order
    assert {r["meta.participant"] for r in p1} == {"P01"}
    # the stimuli are the same for everyone: a condition and repetition keep their seed
    seeds = lambda rows: {(r["distance_m"], r["azimuth_deg"], r["meta.rep"]): r["seed"] for r in rows}
    assert seeds(p1) == seeds(p2)
    # the documented seed rule, reproducible without sonify
    import hashlib
    assert participant_seed(7, "P01") == int.from_bytes(hashlib.sha256(b"7:P01").digest()[:8], "big") >> 1
    b1, b2 = make("P01", "shuffled-blocks"), make("P02", "shuffled-blocks")
    assert key(b1) != key(b2) and [r["meta.rep"] for r in b1] == ["1"] * 12 + ["2"] * 12


def test_a_bad_participant_id_is_refused():
    with pytest.raises(ParameterError, match="--participant 'a b' is not allowed"):
        make_trials([("distance_m", ["1", "2"])], participant="a b")


@pytest.mark.parametrize("order", ["shuffled", "shuffled-blocks"])
@pytest.mark.parametrize("pid", ["P01", "P07", "anna"])
def test_the_readme_participant_rule_reimplemented_from_its_words_gives_the_same_order(order, pid):
    """An independent implementation of README's words (hashlib + numpy, no sonify): the seed is
    the first 8 bytes of sha256("SEED:ID"), big-endian, shifted right by one bit; the order is
    default_rng(seed).permutation of the table (repetitions in turn, factors in their order), or
    one permutation per repetition for shuffled-blocks."""
    import hashlib
    import itertools

    factors = [("distance_m", ["0.3", "1", "2"]), ("azimuth_deg", ["-30", "0", "30"])]
    reps, seed = 3, 11
    rows = make_trials(factors, reps=reps, seed=seed, order=order, participant=pid)[1]
    got = [(r["meta.rep"], r["distance_m"], r["azimuth_deg"]) for r in rows]
    value = int.from_bytes(hashlib.sha256(f"{seed}:{pid}".encode("utf-8")).digest()[:8], "big") >> 1
    rng = np.random.default_rng(value)
    table = [(str(rep), d, a) for rep in range(1, reps + 1) for d, a in itertools.product(*[v for _, v in factors])]
    if order == "shuffled":
        want = [table[i] for i in rng.permutation(len(table))]
    else:
        n = len(table) // reps
        want = [t for r in range(reps) for t in [table[r * n: (r + 1) * n][i] for i in rng.permutation(n)]]
    assert got == want
    # and the participant seed is used: the plain seed's order differs
    plain = make_trials(factors, reps=reps, seed=seed, order=order)[1]
    assert got != [(r["meta.rep"], r["distance_m"], r["azimuth_deg"]) for r in plain]
