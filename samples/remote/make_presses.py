"""Make presses.mid, the remote script in this folder: python samples/remote/make_presses.py [OUT.mid]

Two presses the built-in remote map (sonify/data/remote-default.toml) understands, for
``--remote-script`` (README, "Remote control"), over the 8 s street scene:

  2.0 s   Program Change 1 (channel 1)        -> preset 2, default
  5.0 s   note 60 (C4) on, off at 5.2 s        -> next preset: 3, quiet

Written with sonify.remote.script.write_midi_script (one track, 120 bpm, 480 ticks a beat).
"""

from __future__ import annotations

import sys
from pathlib import Path

import mido

from sonify.remote.script import write_midi_script

#: (time in s, message): what presses.mid holds
PRESSES = [
    (2.0, mido.Message("program_change", program=1, channel=0)),
    (5.0, mido.Message("note_on", note=60, velocity=100, channel=0)),
    (5.2, mido.Message("note_off", note=60, velocity=0, channel=0)),
]


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent / "presses.mid"
    write_midi_script(out, PRESSES)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
