"""Cross toolchains and emulators of the embedded targets: what is installed, strict cross
builds of one controller, and what the object files say (sizes, per-function .text, the
stack frames of ``-fstack-usage``, the library calls)."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ctrlgen.codegen.generate import WORD_DIRS
from ctrlgen.codegen.render import prefix_for
from ctrlgen.design.designs import CONTROLLERS
from ctrlgen.sil.build import STRICT as HOST_STRICT

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"
OPT_LEVELS = ("-O2", "-Os")
DEFAULT_OPT = "-Os"
# the test program uses GNU asm and register variables (semihosting), so it is gnu99
PROGRAM_FLAGS = ("-std=gnu99", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-Os")


class TargetError(RuntimeError):
    """A cross build, a link or an emulated run failed; the message has the tool's output."""


@dataclass(frozen=True)
class Target:
    name: str
    label: str  # short name for tables
    cc: str
    size: str
    cflags: tuple[str, ...]
    words: tuple[int, ...]
    emulator: str
    machine: str  # the emulator's board
    packages: str  # Debian packages that provide the tools
    memory: tuple[str, str] | None = None  # Cortex-M: lengths of code (at 0) and RAM (at 0x20000000)
    clock_hz: int = 16_000_000  # the emulated board's core clock

    @property
    def cortex_m(self) -> bool:
        return self.memory is not None

    @property
    def nm(self) -> str:
        return self.size.removesuffix("size") + "nm"

    def missing(self, emulate: bool = False) -> list[str]:
        """What this target lacks: tools not on PATH (the emulator too when ``emulate``), a C
        library without <stdint.h>, an emulator without the board."""
        tools = [self.cc, self.size] + ([self.emulator] if emulate else [])
        miss = [t for t in tools if shutil.which(t) is None]
        if self.cc not in miss and not _has_stdint(self.cc, self.cflags):
            miss.append(f"the C library of {self.cc} (<stdint.h>)")
        if emulate and self.emulator not in miss and not _emulator_ok(self.emulator, self.machine):
            miss.append(f"{self.emulator} with {self.machine}")
        return miss

    def skip_reason(self, emulate: bool = False) -> str | None:
        miss = self.missing(emulate)
        if not miss:
            return None
        return f"{self.name}: {', '.join(miss)} not available (make target-setup: apt-get install {self.packages})"


ARM_PACKAGES = "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
TARGETS = {
    "cortex-m4": Target(
        name="cortex-m4",
        label="M4",
        cc="arm-none-eabi-gcc",
        size="arm-none-eabi-size",
        cflags=("-mcpu=cortex-m4", "-mthumb"),
        words=(32, 16),
        emulator="qemu-system-arm",
        machine="mps2-an386",
        packages=ARM_PACKAGES,
        memory=("4M", "4M"),
        clock_hz=25_000_000,
    ),
    # QEMU's microbit is a Cortex-M0; the M0+ has the same instruction set (ARMv6-M), so code
    # built for the M0+ runs on it and executes the same instructions
    "cortex-m0plus": Target(
        name="cortex-m0plus",
        label="M0+",
        cc="arm-none-eabi-gcc",
        size="arm-none-eabi-size",
        cflags=("-mcpu=cortex-m0plus", "-mthumb"),
        words=(32, 16),
        emulator="qemu-system-arm",
        machine="microbit",
        packages=ARM_PACKAGES,
        memory=("256K", "16K"),
    ),
    "atmega328p": Target(
        name="atmega328p",
        label="AVR",
        cc="avr-gcc",
        size="avr-size",
        cflags=("-mmcu=atmega328p",),
        words=(16, 32),
        emulator="simavr",
        machine="atmega328p",
        packages="gcc-avr avr-libc simavr",
    ),
}


@cache
def _has_stdint(cc: str, cflags: tuple[str, ...]) -> bool:
    """Whether ``cc`` compiles a file that includes <stdint.h> (its C library is installed)."""
    with tempfile.TemporaryDirectory(prefix="ctrlgen-probe-") as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("#include <stdint.h>\nint32_t probe(int16_t x) { return (int32_t)x * 2; }\n")
        try:
            res = subprocess.run([cc, *cflags, "-c", src.name, "-o", "probe.o"], cwd=tmp, capture_output=True, text=True)
        except OSError:
            return False
        return res.returncode == 0


@cache
def _emulator_ok(emulator: str, machine: str) -> bool:
    """Whether the emulator knows the board the test program is built for."""
    cmd = [emulator, "-M", "help"] if emulator.startswith("qemu") else [emulator, "--list-cores"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return machine in (res.stdout + res.stderr).split()  # a word of the list (microbit, mps2-an386, atmega328p)


def run_tool(cmd: list[str], cwd: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise TargetError(f"{' '.join(cmd)}: no exit after {timeout:.0f} s (in {cwd})") from e
    if res.returncode != 0:
        raise TargetError(f"{' '.join(cmd)} failed (exit {res.returncode}) in {cwd}:\n{res.stdout}{res.stderr}")
    return res


# --------------------------------------------------------------------------- one controller


def strict_flags(opt: str = DEFAULT_OPT) -> tuple[str, ...]:
    """The host build's strict flags with the optimisation level ``opt``."""
    if opt not in OPT_LEVELS:
        raise ValueError(f"opt: {opt!r} is not one of {', '.join(OPT_LEVELS)}")
    return (*HOST_STRICT, opt)


def compile_controller(target: Target, source_dir: Path, prefix: str, out_dir: Path, opt: str = DEFAULT_OPT) -> Path:
    """``<prefix>.c`` compiled with the strict flags for ``target`` (and ``-fstack-usage``, which
    writes the .su file next to the object); returns the object file."""
    obj = out_dir / f"{prefix}.{target.name}{opt}.o"
    cmd = [
        target.cc,
        *strict_flags(opt),
        *target.cflags,
        "-fstack-usage",
        f"-I{source_dir}",
        "-c",
        str(source_dir / f"{prefix}.c"),
    ]
    run_tool([*cmd, "-o", str(obj)], out_dir)
    return obj


def object_size(target: Target, obj: Path) -> tuple[int, int, int]:
    """(text, data, bss) of an object, from the cross ``size`` (Berkeley format)."""
    res = run_tool([target.size, "-B", str(obj)], obj.parent)
    lines = res.stdout.strip().splitlines()
    text, data, bss = (int(x) for x in lines[-1].split()[:3])
    return text, data, bss


def symbols(target: Target, elf_or_obj: Path) -> dict[str, tuple[int, int, str]]:
    """Defined symbols: name -> (address, size, nm type letter); sizes from ``nm -S``."""
    res = run_tool([target.nm, "-S", str(elf_or_obj)], elf_or_obj.parent)
    out = {}
    for line in res.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = (int(parts[0], 16), int(parts[1], 16), parts[2])
        elif len(parts) == 3 and parts[1] != "U":
            out[parts[2]] = (int(parts[0], 16), 0, parts[1])
    return out


def function_sizes(target: Target, obj: Path) -> dict[str, int]:
    """Bytes of .text per function of an object."""
    return {n: size for n, (_, size, kind) in symbols(target, obj).items() if kind in "tT" and size > 0}


def library_calls(target: Target, obj: Path) -> list[str]:
    """The undefined symbols of a controller object: the run-time library functions it calls
    (e.g. libgcc's __aeabi_lmul for 64-bit products on cores without SMLAL)."""
    res = run_tool([target.nm, "-u", str(obj)], obj.parent)
    return sorted(line.split()[-1] for line in res.stdout.splitlines() if line.strip())


_SU = re.compile(r"^\S+:\d+:\d+:(\w+)\s+(\d+)\s+(\S+)$")


def stack_usage(obj: Path) -> dict[str, tuple[int, str]]:
    """function -> (bytes, qualifier) from the .su file that ``-fstack-usage`` wrote for ``obj``
    (qualifier "static": the frame is fixed; it excludes what callees in other objects use)."""
    su = obj.with_suffix(".su")
    if not su.is_file():
        raise TargetError(f"{su}: missing (the compiler did not write -fstack-usage output)")
    out = {}
    for line in su.read_text().splitlines():
        m = _SU.match(line.strip())
        if m:
            out[m.group(1)] = (int(m.group(2)), m.group(3))
    return out


# --------------------------------------------------------------------------- all controllers


@dataclass
class SizeRow:
    target: str
    prefix: str
    word: int
    text: int
    data: int
    bss: int


def compile_sizes(target: Target, word: int, generated: Path = GENERATED) -> list[SizeRow]:
    """Compile every controller of ``generated/int<word>`` for ``target``; sizes per controller."""
    source_dir = generated / WORD_DIRS[word]
    rows = []
    with tempfile.TemporaryDirectory(prefix=f"ctrlgen-{target.name}-{word}-") as tmp:
        for name in CONTROLLERS:
            prefix = prefix_for(name, word)
            obj = compile_controller(target, source_dir, prefix, Path(tmp))
            rows.append(SizeRow(target.name, prefix, word, *object_size(target, obj)))
    return rows
