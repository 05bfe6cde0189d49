"""Agent control logic against hand-computed cases: PID, fusion, route."""
from types import SimpleNamespace

import numpy as np
import pytest

import skge_mm.agents as agents
from skge_mm.agents import (ControlFusion, Controls, PIDController, RoadOption,
                            RoutePlanner, WaypointPID)

#: x13's cw from its shipped lws (docs/evaluation.md#driving-agent)
CW_PID = (0.4999566066, 0.4999774828, 0.4999650701)


def test_control_weights_from_x13_lws():
    cw_pid, cw_mlp = agents.control_weights_from_lws(agents.X13_LWS)
    np.testing.assert_allclose(cw_pid, CW_PID, atol=1e-10)
    np.testing.assert_allclose(cw_mlp, [1 - w for w in CW_PID], atol=1e-10)
    assert [round(w, 7) for w in cw_pid] == [0.4999566, 0.4999775, 0.4999651]
    with pytest.raises(ValueError, match='4 values'):
        agents.control_weights_from_lws([1, 1, 1])


def test_pid_window_starts_full_of_zeros():
    pid = PIDController(k_p=1.25, k_i=0.75, k_d=0.3, n=40)
    # 0.5 after 39 zeros: P 0.625, I 0.75 * 0.5/40, D 0.3 * 0.5
    assert pid.step(0.5) == pytest.approx(0.625 + 0.009375 + 0.15)
    assert pid.step(0.5) == pytest.approx(0.625 + 0.75 * 1.0 / 40)
    assert pid.step(-0.5) == pytest.approx(-0.625 + 0.75 * 0.5 / 40 - 0.3)
    for _ in range(40):  # the window forgets beyond n steps
        pid.step(1.0)
    assert pid.step(1.0) == pytest.approx(1.25 + 0.75)
    pid.reset()
    assert list(pid.window) == [0.0] * 40


def test_waypoint_pid_straight_and_right_turn():
    pid = WaypointPID()
    out = pid.step([[0, -2], [0, -4], [0, -6]], speed=3.0)  # 4 m/s ahead
    assert out.angle == pytest.approx(0.0, abs=1e-12)
    assert out.steer == pytest.approx(0.0, abs=1e-12)
    assert out.desired_speed == pytest.approx(4.0)
    assert out.delta == 0.25  # clip(4 - 3, 0, 0.25)
    assert out.throttle == 0.75  # 5*.25 + .5*.25/40 + 1*.25 = 1.503 → 0.75
    assert out.brake == 0.0
    slow = WaypointPID().step([[0, -1], [0, -2.05], [0, -3]], speed=2.0)
    # desired 2.1 m/s, delta 0.1: 5*.1 + .5*.1/40 + 1*.1
    assert slow.throttle == pytest.approx(0.60125)
    right = WaypointPID().step([[1, -1], [2, -2], [3, -3]], speed=10.0)
    assert right.aim == pytest.approx((1.5, 1.5))
    assert right.angle == pytest.approx(0.5)  # 45° right → +0.5
    assert right.steer == pytest.approx(1.25 * .5 + .75 * .5 / 40 + .3 * .5)
    assert right.throttle == 0.0  # faster than desired: delta 0
    left = WaypointPID().step([[-4, -1], [-8, -2], [0, 0]], speed=0.0)
    assert left.steer == -1.0  # clipped


def test_prepare_mlp_controls_clips_and_rounds():
    c = agents.prepare_mlp_controls(1.7, 0.9, 0.5)
    assert (c.steer, c.throttle, c.brake) == (1.0, 0.75, 0.0)  # half→even
    c = agents.prepare_mlp_controls(-3.0, -0.1, 0.51)
    assert (c.steer, c.throttle, c.brake) == (-1.0, 0.0, 1.0)
    assert agents.prepare_mlp_controls(0.2, 0.3, 1.5).brake == 2.0


def _mix(i, pid, mlp):
    return CW_PID[i] * pid + (1 - CW_PID[i]) * mlp


PID_ON, PID_OFF = Controls(0.4, 0.6, 0.0), Controls(0.4, 0.1, 0.0)
MLP_ON, MLP_OFF = Controls(-0.2, 0.3, 0.0), Controls(-0.2, 0.15, 1.0)
MLP_OFF_NO_BRAKE = Controls(-0.2, 0.15, 0.0)


@pytest.mark.parametrize('pid, mlp, expected', [
    (PID_ON, MLP_ON, (_mix(0, .4, -.2), _mix(1, .6, .3), 0.0)),
    (PID_ON, MLP_OFF, (0.4, 0.6, 0.0)),
    (PID_OFF, MLP_ON, (-0.2, 0.3, 0.0)),
    (PID_OFF, MLP_OFF, (_mix(0, .4, -.2), 0.0, 1.0)),
    (PID_OFF, MLP_OFF_NO_BRAKE, (_mix(0, .4, -.2), 0.0, CW_PID[2])),
])
def test_fusion_one_of(pid, mlp, expected):
    out = ControlFusion('one_of')(pid, mlp)
    assert (out.steer, out.throttle, out.brake) == pytest.approx(expected)
    assert out.mode == 'one_of' and out.mlp is mlp


@pytest.mark.parametrize('pid, mlp, expected', [
    (PID_ON, MLP_ON, (_mix(0, .4, -.2), _mix(1, .6, .3), 0.0)),
    (PID_ON, MLP_OFF, (_mix(0, .4, -.2), 0.0, 1.0)),
    (PID_OFF, MLP_ON, (_mix(0, .4, -.2), 0.0, CW_PID[2])),
    (PID_OFF, MLP_OFF_NO_BRAKE, (_mix(0, .4, -.2), 0.0, 0.4999650701)),
])
def test_fusion_both_must(pid, mlp, expected):
    out = ControlFusion('both_must')(pid, mlp)
    assert (out.steer, out.throttle, out.brake) == pytest.approx(expected)


@pytest.mark.parametrize('mode, pid, mlp, expected', [
    ('pid_only', PID_ON, MLP_OFF, (0.4, 0.6, 0.0)),
    ('pid_only', PID_OFF, MLP_ON, (0.4, 0.0, 1.0)),
    ('mlp_only', PID_OFF, MLP_ON, (-0.2, 0.3, 0.0)),
    ('mlp_only', PID_ON, MLP_OFF, (-0.2, 0.0, 1.0)),
    ('mlp_only', PID_ON, MLP_OFF_NO_BRAKE, (-0.2, 0.0, 0.0)),
])
def test_fusion_single_agent_modes(mode, pid, mlp, expected):
    out = ControlFusion(mode)(pid, mlp)
    assert (out.steer, out.throttle, out.brake) == pytest.approx(expected)


def test_fusion_threshold_is_inclusive_and_mix_is_clipped():
    fusion = ControlFusion('one_of', min_act_thrt=0.2)
    out = fusion(Controls(1.0, 0.2, 0.0), Controls(1.0, 0.2, 0.0))
    assert out.brake == 0.0 and out.throttle == pytest.approx(0.2)
    out = ControlFusion('one_of', lws=(1, 0, 0, 0))(  # cw_pid = 1, cw_mlp 0
        Controls(1.0, 0.7, 0.0), Controls(1.0, 0.7, 0.0))
    assert (out.steer, out.throttle) == (1.0, 0.7)
    with pytest.raises(ValueError, match='not one of'):
        ControlFusion('average')


def test_route_planner_pops_within_min_distance():
    planner = RoutePlanner(4.0, 50.0)
    planner.route.extend((np.array(p, float), RoadOption.LANEFOLLOW) for p in
                         ([0, 0], [3, 0], [6, 0], [20, 0], [80, 0], [90, 0]))
    node, cmd = planner.run_step([0.0, 0.0])  # node 1 at 3 m: pop node 0
    assert node.tolist() == [6.0, 0.0] and cmd == RoadOption.LANEFOLLOW
    assert len(planner.route) == 5
    node, _ = planner.run_step([5.5, 0.0])  # 6 m node within 4 m: pop to it
    assert node.tolist() == [20.0, 0.0] and len(planner.route) == 4
    node, _ = planner.run_step([5.5, 0.0])  # nothing new within range
    assert node.tolist() == [20.0, 0.0] and len(planner.route) == 4
    # the 90 m node is 1 m away but 74 m along the route: past the look-ahead
    node, _ = planner.run_step([89.0, 0.0])
    assert node.tolist() == [20.0, 0.0] and len(planner.route) == 4
    node, _ = planner.run_step([79.0, 0.0])  # pops 6 and 20, up to 80
    assert node.tolist() == [90.0, 0.0] and len(planner.route) == 2
    planner.run_step([90.0, 0.0])
    assert len(planner.route) == 2
    planner.route.popleft()
    assert planner.run_step([0.0, 0.0])[0].tolist() == [90.0, 0.0]


def test_route_planner_gps_route_in_metres():
    planner = RoutePlanner(4.0, 50.0)
    plan = [({'lat': 1e-4, 'lon': -2e-4, 'z': 0.0}, RoadOption.LEFT),
            ({'lat': 3e-4, 'lon': 0.0, 'z': 0.0}, 1)]
    planner.set_route(plan, gps=True)
    np.testing.assert_allclose(planner.route[0][0],
                               [11.132460662786, -22.263898189])
    np.testing.assert_allclose(
        agents.gps_to_metres([3e-4, 0.0, 5.0]), [33.397381988358, 0.0])
    assert planner.run_step([0.0, 0.0])[1] == 1
    assert agents.road_option_value(RoadOption.LEFT) == 1
    with pytest.raises(RuntimeError, match='no route'):
        RoutePlanner(4.0, 50.0).run_step([0.0, 0.0])


def test_route_planner_set_nodes_keeps_metres():
    nodes = [([0, 0], 4), ([3.0, 0.0], 4), (np.array([6, 0.5]), 1)]
    planner = RoutePlanner(4.0, 50.0, mean=(1.0, 1.0))
    planner.set_nodes(nodes)  # metres as given: no mean, no scale
    assert [(xy.tolist(), c) for xy, c in planner.route] == [
        ([0.0, 0.0], 4), ([3.0, 0.0], 4), ([6.0, 0.5], 1)]
    assert all(xy.dtype == np.float64 for xy, _ in planner.route)
    assert planner.run_step([0.0, 0.0])[0].tolist() == [6.0, 0.5]


def test_expert_command_nodes_differ_from_the_leaderboard_by_one():
    from skge_mm.datasets.synthetic.expert import command_nodes
    from skge_mm.datasets.synthetic.geometry import Polyline
    points = np.stack([np.arange(201.0), np.zeros(201)], 1)
    assert command_nodes(Polyline(points)) == [0, 51, 102, 153, 200]
    route = [(_transform(float(i), 0.0), RoadOption.LANEFOLLOW)
             for i in range(201)]
    assert agents.downsample_route(route, 50) == [0, 52, 104, 156, 200]


def _transform(x, y):
    return SimpleNamespace(location=SimpleNamespace(x=x, y=y, z=0.0))


def test_downsample_route_like_the_leaderboard():
    lf, left, cll = (RoadOption.LANEFOLLOW, RoadOption.LEFT,
                     RoadOption.CHANGELANELEFT)
    cmds = [lf] * 60 + [left] * 5 + [cll] * 2 + [lf] * 10
    route = [(_transform(float(i), 0.0), c) for i, c in enumerate(cmds)]
    ids = agents.downsample_route(route, 50)
    # start, >50 m travelled (index 52), LEFT starts, both lane changes,
    # nothing right after a lane change, the end
    assert ids == [0, 52, 60, 65, 66, 76]


def test_vehicle_control_fallback_clamps():
    control = agents.make_vehicle_control(1.5, 0.9, float('nan'))
    if not agents.CARLA_AVAILABLE:
        assert isinstance(control, agents.PlainVehicleControl)
        assert control.hand_brake is False and control.reverse is False
    # carla.VehicleControl stores float32
    assert (control.steer, control.throttle, control.brake) == pytest.approx(
        (1.0, 0.9, 0.0))
    control = agents.make_vehicle_control(-2.0, -1.0, 2.0)
    assert (control.steer, control.throttle, control.brake) == (-1.0, 0.0, 1.0)
