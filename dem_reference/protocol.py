"""The DEM's clog-clearing protocol and sampling (:class:`Protocol`, SI units): the
paper's (a clog cleared at the first check without exits) or the experiment's (a flush
wait, so that a clog may end by itself), the bar and the fill's settling thresholds.
Shared by the fill (:mod:`dem_reference.fill`) and the discharge
(:mod:`dem_reference.silo`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from clogmodel.clogs import STOP_THRESHOLD
from clogmodel.scene import check_value

__all__ = ["Protocol"]


@dataclass(frozen=True)
class Protocol:
    """Discharge protocol and sampling (SI units).

    check_interval: exits are counted every this long; none means a clog [s].
    flush_wait: None (the paper's DEM protocol): a clog is cleared at the first check
        without exits; a number [s] (the experiment's protocol, ``release.flush_wait``
        of the reduced model's parameters): a stop is cleared at the first check once
        it has lasted this long, so that a clog may end by itself before (inf: never
        cleared, the run ends blocked).
    flush_remove_radius: grains this close to the orifice centre are removed [m].
    flush_radius: grains this close to the orifice centre are flushed upwards [m];
        None: 5 d (the half circle of ``hard_near``).
    flush_speed: upward speed of the air stream of the flush [m/s].
    flush_rate: drag rate of the air on a grain [1/s]: a grain within flush_radius
        gets the force m flush_rate (flush_speed - v_y), at most m flush_rate
        flush_speed when held (default 1000/s x 0.2 m/s = 20 g) and never
        faster than the air, so a flush lifts a blocked arch against the column
        above without throwing a small fill around. The paper gives no magnitude:
        "moved upwards within 0.1 s"; 0.2 m/s x 0.1 s = 2 cm.
    flush_duration: length of the flush [s].
    arch_probe: a stop this long gets its arch recorded (for stops that end by
        themselves before a check) [s].
    sample_interval: the fill series is sampled this often [s].
    stop_threshold: the analysis threshold stored in the record [s].
    bar_length: length of the pressure bar centred on the orifice [m].
    settle_speed: the fill is settled when the rms grain speed is below this [m/s].
    settle_time_max: give up settling after this long [s] (meta says so).
    fill_drag: linear drag on the grains while they are poured [1/s]: terminal speed
        g / fill_drag, so that the soft grains are not crushed by the falling column
        (the settled packing is static, so it does not depend on the drag).
    """
    check_interval: float = 1.0
    flush_wait: float | None = None
    flush_remove_radius: float = 5e-3
    flush_radius: float | None = None
    flush_speed: float = 0.2
    flush_rate: float = 1000.0
    flush_duration: float = 0.1
    arch_probe: float = 0.5
    sample_interval: float = 0.05
    stop_threshold: float = STOP_THRESHOLD
    bar_length: float = 0.04
    settle_speed: float = 5e-3
    settle_time_max: float = 5.0
    fill_drag: float = 40.0

    def __post_init__(self):
        p = "protocol"
        check_value(f"{p}.check_interval", self.check_interval, 0, 1e4, lo_open=True, unit="s")
        if self.flush_wait is not None:
            check_value("release.flush_wait", self.flush_wait, 0, math.inf, unit="s")
        check_value(f"{p}.flush_remove_radius", self.flush_remove_radius, 0, 1, unit="m")
        if self.flush_radius is not None:
            check_value(f"{p}.flush_radius", self.flush_radius, 0, 1, unit="m")
        check_value(f"{p}.flush_speed", self.flush_speed, 0, 100, unit="m/s")
        check_value(f"{p}.flush_rate", self.flush_rate, 0, 1e5, unit="1/s")
        check_value(f"{p}.flush_duration", self.flush_duration, 0, 1e3, unit="s")
        check_value(f"{p}.arch_probe", self.arch_probe, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.sample_interval", self.sample_interval, 0, 10, lo_open=True, unit="s")
        check_value(f"{p}.stop_threshold", self.stop_threshold, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.bar_length", self.bar_length, 0, 100, lo_open=True, unit="m")
        check_value(f"{p}.settle_speed", self.settle_speed, 0, 10, lo_open=True, unit="m/s")
        check_value(f"{p}.settle_time_max", self.settle_time_max, 0, 1e4, lo_open=True, unit="s")
        check_value(f"{p}.fill_drag", self.fill_drag, 0, 1e4, unit="1/s")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if self.flush_wait is None:     # the paper's protocol: the layout of before
            d.pop("flush_wait")
        return d
