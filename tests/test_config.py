import os
from pathlib import Path

import pytest

from robot_app.config import DEFAULT_CONFIG_PATH, documented_keys, load_config
from robot_app.errors import ConfigError

GOOD = DEFAULT_CONFIG_PATH.read_text()


def write(tmp_path: Path, text: str) -> str:
    (tmp_path / "config").mkdir(exist_ok=True)
    (tmp_path / "config" / "robot.toml").write_text(text)
    os.chdir(tmp_path)
    return "config/robot.toml"


@pytest.fixture(autouse=True)
def _keep_cwd():
    cwd = os.getcwd()
    yield
    os.chdir(cwd)


def test_default_config_loads_typed_and_frozen():
    cfg = load_config(DEFAULT_CONFIG_PATH)
    assert cfg.robot.radius_m == 0.18
    assert isinstance(cfg.map.bare_free_min_gray, int)
    assert cfg.graph.connection_spacing_m == 1.0
    with pytest.raises(AttributeError):
        cfg.robot.radius_m = 1.0  # type: ignore[misc]


def test_out_of_range_names_file_section_key_and_rule(tmp_path):
    p = write(tmp_path, GOOD.replace("radius_m = 0.18", "radius_m = -0.1"))
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == "config/robot.toml [robot] radius_m = -0.1: must be above 0"


@pytest.mark.parametrize("old,new,message", [
    ("radius_m = 0.18", "radius_m = \"big\"",
     "config/robot.toml [robot] radius_m = 'big': must be a number"),
    ("radius_m = 0.18", "radius_m = true",
     "config/robot.toml [robot] radius_m = true: must be a number"),
    ("bare_free_min_gray = 250", "bare_free_min_gray = 250.5",
     "config/robot.toml [map] bare_free_min_gray = 250.5: must be an integer"),
    ("bare_free_min_gray = 250", "bare_free_min_gray = 300",
     "config/robot.toml [map] bare_free_min_gray = 300: must be at most 255"),
    ("stub_length_m = 0.4", "stub_length_m = -1",
     "config/robot.toml [graph] stub_length_m = -1: must be at least 0"),
    ("v_min_m_s = 0.05", "v_min_m_s = 0.5",
     "config/robot.toml [robot] v_min_m_s = 0.5: must not be above v_max_m_s = 0.3"),
])
def test_bad_values(tmp_path, old, new, message):
    p = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == message


def test_unknown_key(tmp_path):
    p = write(tmp_path, GOOD.replace("radius_m = 0.18", "radius_m = 0.18\nradiuss_m = 1"))
    with pytest.raises(ConfigError, match=r"\[robot\] radiuss_m: unknown key \(known: "
                                          r"radius_m, v_max_m_s, v_min_m_s, push_capability_n\)"):
        load_config(p)


def test_unknown_section(tmp_path):
    p = write(tmp_path, GOOD + "\n[lidar]\nport = 1\n")
    with pytest.raises(ConfigError, match=r"config/robot.toml \[lidar\]: unknown section"):
        load_config(p)


def test_missing_key_and_section(tmp_path):
    p = write(tmp_path, GOOD.replace("v_max_m_s = 0.3\n", ""))
    with pytest.raises(ConfigError, match=r"\[robot\] v_max_m_s: missing \(required: top speed"):
        load_config(p)
    start = GOOD.index("[graph]")
    p = write(tmp_path, GOOD[:start])
    with pytest.raises(ConfigError, match=r"config/robot.toml \[graph\]: missing section"):
        load_config(p)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="nowhere.toml: no such file"):
        load_config(tmp_path / "nowhere.toml")
    p = write(tmp_path, "[robot\nradius_m = 1")
    with pytest.raises(ConfigError, match="config/robot.toml: not valid TOML"):
        load_config(p)


def test_environment_variable_names_the_file(tmp_path, monkeypatch):
    p = tmp_path / "alt.toml"
    p.write_text(GOOD.replace("radius_m = 0.18", "radius_m = 0.25"))
    monkeypatch.setenv("ROBOT_APP_CONFIG", str(p))
    assert load_config().robot.radius_m == 0.25


def test_every_key_is_documented_in_the_shipped_file():
    lines = GOOD.splitlines()
    for section, keys in documented_keys().items():
        assert f"[{section}]" in lines
        for k in keys:
            i = next(i for i, line in enumerate(lines) if line.startswith(f"{k} ="))
            assert lines[i - 1].startswith("#"), f"{k} has no comment above it"


def test_driver_sections_build_drivers(tmp_path):
    from drivers.factory import make_base, make_camera, make_laser
    from drivers.fakes import FakeBase, FakeLaser
    from drivers.hokuyo.driver import HokuyoLaser
    from drivers.kobuki.driver import KobukiBase
    cfg = load_config(DEFAULT_CONFIG_PATH)
    assert isinstance(make_base(cfg.base), KobukiBase)
    assert make_base(cfg.base).section.port == "/dev/kobuki"
    assert isinstance(make_laser(cfg.laser), HokuyoLaser)
    assert make_camera(cfg.camera).exposure is None          # -1: left to the device
    p = write(tmp_path, GOOD.replace('driver = "kobuki"', 'driver = "fake"')
              .replace('driver = "hokuyo"', 'driver = "fake"'))
    fake = load_config(p)
    assert isinstance(make_base(fake.base), FakeBase)
    assert isinstance(make_laser(fake.laser), FakeLaser)


def test_driver_choice_and_steps_are_checked(tmp_path):
    p = write(tmp_path, GOOD.replace('driver = "kobuki"', 'driver = "roomba"'))
    with pytest.raises(ConfigError, match=r"\[base\] driver = 'roomba': must be one of "
                                          r"kobuki, fake, sim"):
        load_config(p)
    p = write(tmp_path, GOOD.replace("last_step = 725", "last_step = 10"))
    with pytest.raises(ConfigError, match=r"\[laser\] last_step = 10: must not be below"):
        load_config(p)


def test_scene_band_is_checked_and_reaches_the_scene_tracking(tmp_path):
    from robot_app.perception.scene_tracking import scene_params
    cfg = load_config(write(tmp_path, GOOD))
    sp = scene_params(cfg.scene)
    assert sp.approach_rows == (0.0, 0.3) and sp.floor_drop_m == 0.012
    p = write(tmp_path, GOOD.replace("approach_bottom = 0.3", "approach_bottom = 0.0"))
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == ("config/robot.toml [scene] approach_bottom = 0.0: must be "
                            "greater than approach_top = 0.0 (the band's bottom row lies "
                            "below its top row)")


def test_the_driver_sections_defaults_are_the_shipped_values():
    from drivers.sections import BaseSection, CameraSection, LaserSection
    cfg = load_config(DEFAULT_CONFIG_PATH)
    assert (cfg.base, cfg.laser, cfg.camera) == (BaseSection(), LaserSection(),
                                                 CameraSection())


def test_a_driver_sections_rule_is_a_config_error_naming_the_file(tmp_path):
    p = write(tmp_path, GOOD.replace("last_step = 725", "last_step = 3"))
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert str(e.value) == ("config/robot.toml [laser] last_step = 3: must not be below "
                            "first_step = 44")


class Provider:
    """Stands in for sim.provider.SimDrivers: records what it was asked to build."""

    def __init__(self):
        self.built = []

    def base(self, section):
        self.built.append(("base", section))
        return "sim base"

    def laser(self, section):
        self.built.append(("laser", section))
        return "sim laser"

    def camera(self, section):
        self.built.append(("camera", section))
        return "sim camera"


def test_sim_drivers_come_from_the_provider_and_need_one():
    from drivers.factory import make_base, make_camera, make_laser
    from drivers.interfaces import DriverError
    from drivers.sections import BaseSection, CameraSection, LaserSection
    base, laser, camera = (BaseSection(driver="sim"), LaserSection(driver="sim"),
                           CameraSection(driver="sim"))
    sim = Provider()
    assert make_base(base, sim=sim) == "sim base"
    assert make_laser(laser, sim=sim) == "sim laser"
    assert make_camera(camera, sim=sim) == "sim camera"
    assert sim.built == [("base", base), ("laser", laser), ("camera", camera)]
    for make, section, name in ((make_base, base, "base"), (make_laser, laser, "laser"),
                                (make_camera, camera, "camera")):
        with pytest.raises(DriverError) as e:
            make(section)
        assert str(e.value) == (f'[{name}] driver = "sim" runs only inside the simulator '
                                f"(robot-app run --sim SCENE)")


def test_the_simulators_provider_builds_from_the_sections():
    from drivers.factory import make_base, make_laser
    from drivers.sections import BaseSection, LaserSection
    from sim.provider import SimDrivers
    from sim.sim_drivers import SimBase, SimLaser
    from sim.world import World
    from tests.sensor_helpers import camera, foam
    sim = SimDrivers(World(foam(), []), camera().scaled(0.25), seed=3)
    base = make_base(BaseSection(driver="sim", cmd_timeout_s=0.3), sim=sim)
    laser = make_laser(LaserSection(driver="sim", mount_x_m=0.05, max_range_m=4.0), sim=sim)
    assert isinstance(base, SimBase) and base.cmd_timeout_s == 0.3
    assert isinstance(laser, SimLaser) and (laser.mount_x_m, laser.max_range_m) == (0.05, 4.0)
