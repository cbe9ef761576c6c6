"""Resume verifies the files, not only the sidecars: a trial is unchanged only when its WAV (and
each side file) still has the length and sha256 its sidecar records, and its spec hash (which
covers the encoder's package and version) matches. Each test failed before that was so."""

import json

import pytest

from sonify.encoders import registry
from sonify.experiments import prepare as prepare_mod
from sonify.experiments.batch import run_batch
from sonify.experiments.prepare import Options

from experiments.stimtools import manifest, table

TEXT = "trial_id,preset,azimuth_deg,elevation_deg,distance_m\na,visual-system,2,0,1\nb,visual-system,2,0,2\n"


def rendered(tmp_path, text=TEXT):
    opts = Options(out_dir=tmp_path / "o")
    first = run_batch(table(tmp_path, text), opts, progress="none")
    assert first.rendered == first.total
    return opts, {r["trial_id"]: r["sha256"] for r in manifest(opts.out_dir)}


def again(tmp_path, opts, text=TEXT):
    return run_batch(table(tmp_path, text), opts, progress="none")


def test_the_sidecar_records_the_wavs_length_and_sha256(tmp_path):
    opts, sha = rendered(tmp_path)
    side = json.loads((opts.out_dir / "a.json").read_text())
    wav = opts.out_dir / "a.wav"
    assert side["files"]["a.wav"] == {"bytes": wav.stat().st_size, "sha256": sha["a"]}
    res = again(tmp_path, opts)
    assert (res.rendered, res.unchanged) == (0, 2)           # nothing changed: nothing rendered


def test_a_truncated_wav_is_rendered_again_not_reported_unchanged(tmp_path):
    opts, sha = rendered(tmp_path)
    wav = opts.out_dir / "a.wav"
    data = wav.read_bytes()
    wav.write_bytes(data[: len(data) // 2])                  # a copy cut short, the sidecar intact
    res = again(tmp_path, opts)
    assert (res.rendered, res.unchanged) == (1, 1)
    assert wav.read_bytes() == data
    assert {r["trial_id"]: r["sha256"] for r in manifest(opts.out_dir)} == sha


def test_a_wav_changed_at_the_same_length_is_rendered_again(tmp_path):
    opts, sha = rendered(tmp_path)
    wav = opts.out_dir / "b.wav"
    data = bytearray(wav.read_bytes())
    data[-4] ^= 0x40                                         # one sample of the tail
    wav.write_bytes(bytes(data))
    res = again(tmp_path, opts)
    assert (res.rendered, res.unchanged) == (1, 1)
    assert manifest(opts.out_dir)[1]["sha256"] == sha["b"]


def test_a_sidecar_without_the_file_record_renders_again(tmp_path):
    """A kill between the WAV and the sidecar's file record, or a folder from an older sonify."""
    opts, _ = rendered(tmp_path)
    p = opts.out_dir / "a.json"
    side = json.loads(p.read_text())
    del side["files"]
    p.write_text(json.dumps(side))
    assert (again(tmp_path, opts).rendered) == 1


def test_a_truncated_belt_wav_renders_the_trial_again(tmp_path):
    text = "trial_id,preset,duration_s,ramp_ms,belt_pattern,distance_m\nk,varde-belt,1,10,blocked,2.5\n"
    opts, _ = rendered(tmp_path, text)
    belt = opts.out_dir / "k.belt.wav"
    data = belt.read_bytes()
    belt.write_bytes(data[:-256])
    res = again(tmp_path, opts, text)
    assert (res.rendered, res.unchanged) == (1, 0)
    assert belt.read_bytes() == data


def test_an_upgraded_encoder_package_renders_again(tmp_path, monkeypatch):
    """The version lookup (the distribution behind the encoder's entry point) is replaced to say
    0.2.0, as after ``pip install -U``: the spec hash changes and every trial is rendered again."""
    opts, _ = rendered(tmp_path)
    spec = {r["trial_id"]: r["spec_sha256"] for r in manifest(opts.out_dir)}
    real = registry._origin

    def upgraded(ep):
        o = real(ep)
        return registry.Origin(o.distribution, "0.2.0", o.value)

    monkeypatch.setattr(registry, "_origin", upgraded)
    monkeypatch.setattr(prepare_mod, "_PACKAGES", {})
    res = again(tmp_path, opts)
    assert (res.rendered, res.unchanged) == (2, 0)
    assert all(r["spec_sha256"] != spec[r["trial_id"]] for r in manifest(opts.out_dir))
    res = again(tmp_path, opts)
    assert (res.rendered, res.unchanged) == (0, 2)          # and stays so while 0.2.0 is installed


def test_the_spec_names_the_encoders_distribution_and_version():
    import sonify

    assert prepare_mod.encoder_packages("tonal") == {"tonal": f"sonify {sonify.__version__}"}
