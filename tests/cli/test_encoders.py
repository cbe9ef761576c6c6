"""`sonify encoders`: one line per registered encoder, in the registry's order."""

from sonify.encoders.registry import available


def test_lists_every_registered_encoder(run_cli):
    code, out, err = run_cli("encoders")
    assert code == 0 and err == ""
    assert out.splitlines() == [f"{name}: {cls.description}" for name, cls in available().items()]
    assert {"tonal", "varde-belt", "ring-belt", "lechal"} <= {line.split(":")[0] for line in out.splitlines()}
