"""Named sea states: `corral sim --scenario NAME`.

| name | what it is | current | wind | waves H_s | image noise |
|---|---|---|---|---|---|
| `lake` | the default: a faint drift | 0.05 m/s | — | — | — |
| `calm` | the paper's ground-vehicle control case: no disturbance | — | — | — | — |
| `river` | the paper's flowing river with wind | 0.3 m/s, varying | 4 m/s, gusting | 0.08 m | — |
| `choppy` | a breezy open reach | 0.15 m/s | 8 m/s, gusting | 0.25 m | — |
| `noisy` | the paper's injected-noise case: calm water, image error | — | — | — | σ = 20 px |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.environment import EnvironmentSpec


@dataclass(frozen=True)
class Scenario:
    name: str
    environment: EnvironmentSpec
    image_noise_px: float = 0.0
    """σ of a Gaussian horizontal error added to where targets appear in each frame."""


SCENARIOS: dict[str, Scenario] = {
    "lake": Scenario("lake", EnvironmentSpec(current_speed_m_s=0.05,
                                             current_toward_rad=math.radians(70))),
    "calm": Scenario("calm", EnvironmentSpec()),
    "river": Scenario("river", EnvironmentSpec(
        current_speed_m_s=0.3, current_toward_rad=math.radians(90),
        current_speed_sigma_m_s=0.05, current_direction_sigma_rad=math.radians(8),
        current_tau_s=240.0, wind_speed_m_s=4.0, wind_from_rad=math.radians(20),
        gust_sigma_m_s=1.5, gust_tau_s=5.0, wave_height_m=0.08,
        wave_from_rad=math.radians(20))),
    "choppy": Scenario("choppy", EnvironmentSpec(
        current_speed_m_s=0.15, current_toward_rad=math.radians(45),
        current_speed_sigma_m_s=0.03, current_direction_sigma_rad=math.radians(10),
        wind_speed_m_s=8.0, wind_from_rad=math.radians(250), gust_sigma_m_s=3.0,
        gust_tau_s=4.0, wave_height_m=0.25, wave_from_rad=math.radians(250))),
    "noisy": Scenario("noisy", EnvironmentSpec(), image_noise_px=20.0),
}
