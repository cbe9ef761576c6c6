"""Where a live belt's rows go (``sonify live --belt-out``): a microcontroller on a serial line
(pyserial) or a Raspberry Pi's PWM pins (gpiozero). Both are optional extras, imported only when
asked for, with a one-line error naming the extra to install.

The serial line protocol (docs/belt-protocol.md), ASCII lines ending in ``\\n``:

- ``sonify-belt 1 keepalive_ms=100 timeout_ms=300``: the version handshake, the first line;
- ``t_s,motor,duty``: one change, exactly a row of the belt schedule CSV (``0.033333,2,0.75``);
- ``k``: keep-alive, sent whenever nothing else was sent for :data:`KEEPALIVE_S`;
- ``off``: every motor off now (sonify is stopping); then the port is closed.

The driver acts on each line as it arrives (the time is for its log) and switches every motor off
when no line came for ``timeout_ms`` (:data:`DRIVER_TIMEOUT_S`): a crashed, killed or unplugged
sonify leaves no motor running.
"""

from __future__ import annotations

from typing import Any

from sonify.errors import DeviceError, ParameterError
from sonify.haptics.schedule import row_text

#: The protocol's version: a driver refuses (all off, ignores rows) a handshake of another major.
PROTOCOL_VERSION = 1
#: Seconds: sonify sends a line at least this often (a keep-alive ``k`` when nothing else).
KEEPALIVE_S = 0.1
#: Seconds without a line after which the driver must switch every motor off (3 keep-alives).
DRIVER_TIMEOUT_S = 0.3
DEFAULT_BAUD = 115200
#: Seconds a write may block on a driver that stops reading before it is counted as failed.
WRITE_TIMEOUT_S = 0.05


def handshake() -> str:
    """The first line a serial driver receives (without its newline)."""
    return (f"sonify-belt {PROTOCOL_VERSION} keepalive_ms={round(KEEPALIVE_S * 1000)} "
            f"timeout_ms={round(DRIVER_TIMEOUT_S * 1000)}")


def parse_belt_out(spec: str) -> tuple[str, Any]:
    """``serial:PORT[,baud]`` -> ("serial", (port, baud)); ``gpio:PIN,PIN,...`` -> ("gpio",
    [pins], motor n on the n-th pin); anything else a one-line ParameterError."""
    kind, sep, target = spec.partition(":")
    if kind == "serial" and sep and target:
        port, _, baud = target.rpartition(",") if "," in target else (target, "", str(DEFAULT_BAUD))
        if not (baud.isdigit() and 50 <= int(baud) <= 4_000_000) or not port:
            raise ParameterError(f"--belt-out {spec}: the baud rate must be a whole number 50..4000000 "
                                 f"(serial:PORT[,baud], e.g. serial:/dev/ttyACM0,{DEFAULT_BAUD})")
        return "serial", (port, int(baud))
    if kind == "gpio" and sep and target:
        pins = [p.strip() for p in target.split(",")]
        if any(not p for p in pins) or len(set(pins)) != len(pins):
            raise ParameterError(f"--belt-out {spec}: the pins must be named once each, comma-separated "
                                 "(gpio:PIN,PIN,..., motor 0 on the first, e.g. gpio:12,13,18,19)")
        return "gpio", [int(p) if p.isdigit() else p for p in pins]
    raise ParameterError(f"--belt-out {spec!r} is not allowed: must be serial:PORT[,baud] "
                         "(a microcontroller, docs/belt-protocol.md) or gpio:PIN,PIN,... (a Raspberry Pi)")


def open_belt_out(spec: str, pwm_hz: float = 200.0):
    """The driver ``spec`` names, opened (a port or pins that cannot be opened: one line)."""
    kind, target = parse_belt_out(spec)
    return SerialOut(*target) if kind == "serial" else GpioOut(target, pwm_hz)


class SerialOut:
    """A microcontroller on a serial line: :meth:`send` writes one protocol line. A driver that
    stops reading or vanishes makes :attr:`error` say why; sending then stops (the driver's own
    timeout switches its motors off) and the audio goes on."""

    def __init__(self, port: str, baud: int = DEFAULT_BAUD) -> None:
        try:
            import serial
        except ImportError:
            raise DeviceError("--belt-out serial: needs pyserial: pip install 'sonify[belt-serial]'") from None
        self.name = f"serial:{port}"
        self._exc = serial.SerialException
        try:
            self.port = serial.serial_for_url(port, baudrate=baud, timeout=0, write_timeout=WRITE_TIMEOUT_S)
        except (serial.SerialException, OSError, ValueError) as e:
            raise DeviceError(f"--belt-out serial:{port}: cannot open the port ({e})") from None
        self.error: str | None = None
        self.send(handshake())

    def send(self, line: str) -> bool:
        """Write ``line`` and its newline; False (and :attr:`error` set) once the port failed."""
        if self.error is not None:
            return False
        try:
            self.port.write((line + "\n").encode("ascii"))
            return True
        except (self._exc, OSError) as e:
            self.error = f"{type(e).__name__}: {e}"
            return False

    def rows(self, rows) -> bool:
        return all([self.send(row_text(t, m, d)) for t, m, d in rows])

    def keepalive(self) -> None:
        self.send("k")

    def all_off(self) -> None:
        self.send("off")

    def close(self) -> None:
        try:
            self.port.flush()
        except (self._exc, OSError):
            pass
        try:
            self.port.close()
        except (self._exc, OSError):
            pass


class GpioOut:
    """PWM pins through gpiozero (``PWMOutputDevice``, ``pwm_hz`` Hz): motor n drives the n-th
    pin; rows for motors beyond the pins are left out (:attr:`missing` counts them)."""

    def __init__(self, pins: list, pwm_hz: float = 200.0) -> None:
        try:
            from gpiozero import PWMOutputDevice
            from gpiozero.exc import GPIOZeroError
        except ImportError:
            raise DeviceError("--belt-out gpio: needs gpiozero: pip install 'sonify[belt-gpio]'") from None
        self.name = "gpio:" + ",".join(map(str, pins))
        self.devices: list[Any] = []
        self.error: str | None = None
        self.missing = 0
        try:
            for p in pins:
                self.devices.append(PWMOutputDevice(p, frequency=pwm_hz, initial_value=0.0))
        except (GPIOZeroError, OSError, ValueError, RuntimeError) as e:
            self.close()
            raise DeviceError(f"--belt-out {self.name}: cannot drive pin {p} ({type(e).__name__}: {e})") from None

    def send(self, line: str) -> bool:
        return True

    def rows(self, rows) -> bool:
        if self.error is not None:
            return False
        try:
            for _, m, d in rows:
                if m < len(self.devices):
                    self.devices[m].value = float(d)
                else:
                    self.missing += 1
            return True
        except Exception as e:  # noqa: BLE001 - a pin that fails: said once, the audio goes on
            self.error = f"{type(e).__name__}: {e}"
            return False

    def keepalive(self) -> None:
        pass

    def all_off(self) -> None:
        for d in self.devices:
            try:
                d.value = 0.0
            except Exception:  # noqa: BLE001 - the others still go off
                pass

    def close(self) -> None:
        for d in self.devices:
            try:
                d.close()
            except Exception:  # noqa: BLE001
                pass
