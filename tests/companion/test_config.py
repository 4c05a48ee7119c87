import pytest

from companion.__main__ import main
from companion.app import endpoints
from companion.config import load_companion_config
from msgs.config import ConfigError


def test_shipped_config_loads_and_instance_picks_ports_and_keys():
    cfg = load_companion_config(overrides={"link.instance": 2})
    url, zen, keys, sysid = endpoints(cfg)
    assert (url, zen, keys.prefix, sysid) == ("udpin://0.0.0.0:14542", "tcp/127.0.0.1:7449", "vtol/3", 3)
    cfg = load_companion_config(overrides={"link.mavlink_url": "serial:///dev/ttyACM0:921600"})
    assert endpoints(cfg)[0] == "serial:///dev/ttyACM0:921600"


@pytest.mark.parametrize(
    "overrides,field",
    [
        ({"camera.source": "usb0"}, "camera.source"),
        ({"tracker.iou_threshold": 1.5}, "tracker.iou_threshold"),
        ({"control.max_descent_speed_m_s": -1.0}, "control.max_descent_speed_m_s"),
        ({"control.bogus": 1}, "control.bogus"),
    ],
)
def test_bad_values_name_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field.split(".")[-1]):
        load_companion_config(overrides=overrides)


def test_cli_refuses_a_bad_camera_and_a_missing_model(capsys, tmp_path):
    """Through the entry point's guard (what ``python -m companion`` runs): status 2, one line."""
    from msgs.cli import guard

    assert guard("python -m companion", main, ["--camera", "usb0"]) == 2
    assert "camera.source" in capsys.readouterr().err
    assert guard("python -m companion", main, ["--model", str(tmp_path / "none.pt")]) == 2
    assert "none.pt" in capsys.readouterr().err
