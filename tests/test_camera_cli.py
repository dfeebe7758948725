"""Bad camera / water knobs on the command line: one line naming the field, exit status 2."""

import pytest


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("water.jerlov=4C", "water.jerlov"),
        ("camera.lamp_power_w=0", "camera.lamp_power_w"),
        ("camera.lamp_power_w=-5", "camera.lamp_power_w"),
        ("camera.exposure_min_s=0.05", "camera.exposure_min_s"),  # above exposure_max_s (0.02)
        ("camera.lamp_shadows=some", "camera.lamp_shadows"),
        ("camera.bit_depth=12", "camera.bit_depth"),
    ],
)
def test_bad_optics_knobs_exit_2_naming_the_field(auvsim_cli, setting, field):
    rc, err = auvsim_cli(["routes", "--set", setting])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err
