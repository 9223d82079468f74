"""The JSON encoders' dataclass-to-dict walk gives exactly the bytes dataclasses.asdict
gave (nested dicts, lists of dicts, tuples, None), for a status line with every field
filled and for a command request."""
import json
from dataclasses import asdict

from swarmctl.bus import records
from swarmctl.bus.records import VehicleStatus


def _asdict_bytes(schema, obj):
    d = {"schema": schema, "version": records.JSON_VERSION, **asdict(obj)}
    return json.dumps(d, separators=(",", ":"), allow_nan=False).encode("utf-8")


def test_status_bytes_equal_the_asdict_encoding():
    st = VehicleStatus(vehicle_id=3, state="formation", t_s=12.5, flavour="px4", mode="OFFBOARD",
                       armed=True, neighbours_heard=2, last_setpoint_age_s=0.02,
                       position_enu_m=(1.0, -2.5, 30.0), speed_mps=0.4,
                       link_ages_s={"1": 0.02, "2": 0.04}, desired_m={"1": 40.0},
                       operator_obstacles=[{"id": "o1", "p_enu_m": [1.0, 2.0, 3.0],
                                            "v_enu_mps": [0.0, 0.0, 0.0], "radius_m": 1.0}],
                       recent_events=[{"n": 0, "t_s": 1.0, "kind": "lifecycle", "text": "x"}])
    data = records.encode_status(st)
    assert records.encode_status(st.__class__(**{**st.__dict__, "position_enu_m": [1.0, -2.5, 30.0]})) \
        == data                                      # a tuple is a JSON list, as before
    assert data == _asdict_bytes(records.SCHEMA_STATUS, st)
    assert records.decode_status(data) == st


def test_command_request_bytes_equal_the_asdict_encoding():
    req = records.CommandRequest(command="formation", args={"preset": "line", "spacing_m": 30.0,
                                                          "ids": [1, 2, 3]})
    assert records.encode_command(req) == _asdict_bytes(records.SCHEMA_CMD_REQUEST, req)
