"""Memory: how many seeds fit side by side, and what a compiled chunk takes on each device."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jax

from ..core.errors import UserError
from .assembly import assemble

if TYPE_CHECKING:
    from ..core.protocols import Task
    from ..experiment import Experiment


def seeds_that_fit(experiment: Experiment, env: Task | None = None, *, memory_share: float = 0.5) -> int:
    """How many seeds of ``experiment`` fit together in ``memory_share`` of the free memory.

    An estimate: a seed's state (archive, emitter and descriptor state) and its
    rollout, each counted three times (input, output, temporaries). ``env`` is
    the experiment's built env, built here if not given.
    """
    env = experiment.env.build() if env is None else env
    state = jax.eval_shape(lambda: assemble(experiment, env).state)
    state_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state))
    rollout_bytes = (
        4 * experiment.batch_size * env.episode_length * (2 * env.observation_size + env.action_size + 8)
        if hasattr(env, "episode_length")
        else 0  # a black-box task's measures are a few floats per solution
    )
    available = free_memory_bytes()
    return max(1, int(memory_share * available // (3 * (state_bytes + rollout_bytes))))


def free_memory_bytes() -> int:
    """Free bytes on this process's first device: its allocator's limit on an accelerator, else free RAM."""
    device = jax.local_devices()[0]
    free = _device_free_bytes(device) if device.platform != "cpu" else None
    return _host_available_bytes() if free is None else free


class OutOfMemoryError(MemoryError, UserError):
    """A run's compiled chunk needs more memory per device than its devices have free."""


@dataclass(frozen=True)
class ProgramMemory:
    """What XLA reserves on each device for one compiled program, from its own accounting.

    The peak is the arguments, outputs and temporaries held at once, less the
    outputs that reuse donated argument buffers (``aliased``).
    """

    arguments: int
    outputs: int
    temporaries: int
    aliased: int

    @classmethod
    def of(cls, compiled: jax.stages.Compiled) -> ProgramMemory:
        """The memory of ``compiled`` per device (a sharded program's is its share's)."""
        stats = compiled.memory_analysis()
        return cls(
            arguments=stats.argument_size_in_bytes,
            outputs=stats.output_size_in_bytes,
            temporaries=stats.temp_size_in_bytes,
            aliased=stats.alias_size_in_bytes,
        )

    @property
    def peak(self) -> int:
        """Peak bytes per device."""
        return self.arguments + self.outputs + self.temporaries - self.aliased


def memory_line(memory: ProgramMemory, devices: Sequence[jax.Device], what: str) -> str:
    """A line giving ``memory``'s peak per device beside the free memory of ``devices``.

    An accelerator's free memory is its own; CPU devices share the host's RAM,
    which is what the line gives for them.
    """
    free, where = _free_on(devices)
    return (
        f"memory: {_gib(memory.peak)} per device on {_count(devices)} for {what} "
        f"(state {_gib(memory.arguments)}, temporaries {_gib(memory.temporaries)}); "
        + (f"{_gib(free)} free {where}" if free is not None else f"free memory unknown {where}")
    )


def check_fits(memory: ProgramMemory, devices: Sequence[jax.Device], what: str) -> None:
    """Refuse, before it runs, a program whose peak exceeds what ``devices`` have free.

    CPU devices share the host's RAM: their peaks add up against it. A device that
    reports no memory limit is not refused: its free memory is unknown.
    """
    free, where = _free_on(devices)
    if free is None:
        return
    shared = len(devices) if devices[0].platform == "cpu" else 1
    if memory.peak * shared > free:
        total = f" ({_gib(memory.peak * shared)} in all)" if shared > 1 else ""
        raise OutOfMemoryError(
            f"{what} needs {_gib(memory.peak)} per device on {_count(devices)}{total}, "
            f"{_gib(free)} free {where}: lower batch_size or env.episode_length, "
            "or run fewer seeds side by side (--parallel-seeds)"
        )


def _free_on(devices: Sequence[jax.Device]) -> tuple[int | None, str]:
    """The free memory ``devices`` draw on and where it is (host RAM for CPU devices, else each device's).

    ``None`` where a device's allocator reports no limit (``memory_stats`` without ``bytes_limit``).
    """
    if devices[0].platform == "cpu":
        return _host_available_bytes(), "in host RAM"
    free = [_device_free_bytes(device) for device in devices]
    return (None if None in free else min(free)), "per device"


def _host_available_bytes() -> int:
    """RAM the host can give without swapping: Linux's ``MemAvailable``, else the free pages."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _device_free_bytes(device: jax.Device) -> int | None:
    stats = device.memory_stats() or {}
    if "bytes_limit" not in stats:
        return None
    return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))


def _count(devices: Sequence[jax.Device]) -> str:
    return f"{len(devices)} {devices[0].platform} device(s)"


def _gib(count: int) -> str:
    return f"{count / 2**30:.2f} GiB"
