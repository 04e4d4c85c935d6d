import copy
import json

import jsonschema
import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st
from referencing import Registry, Resource

from fingerdrive.errors import FormatError
from fingerdrive.io.formats import schema
from fingerdrive.io.scenario import builtin_names, load_scenario, parse_scenario, resolve
from fingerdrive.planning.stroke import OneEuro


def validator():
    registry = Registry().with_resources(
        (f"https://fingerdrive.invalid/schemas/{n}.schema.json", Resource.from_contents(schema(n)))
        for n in ("stroke", "scenario")
    )
    return jsonschema.Draft202012Validator(schema("scenario"), registry=registry)


BASE = {
    "workspace": {"x_m": 0, "y_m": 0, "width_m": 15, "height_m": 10},
    "duration_s": 5,
    "robots": [{"id": "r", "start_pose": [2, 5, 0], "route": {"waypoints_m": [[2, 5], [8, 5]]}}],
}


def test_every_shipped_scenario_loads_and_follows_the_schema():
    names = builtin_names()
    assert {"fig9_kinematic", "fig10_dynamic", "fig11_moving_obstacle"} <= set(names)
    v = validator()
    for name in names:
        path = resolve(name)
        v.validate(json.loads(path.read_text()))
        sc = load_scenario(name)
        assert sc.robots and sc.duration_s > 0
        sc.build()  # every route plans, every robot is placed


def test_a_map_scenario_takes_its_workspace_from_the_map():
    sc = load_scenario("warehouse_map")
    assert sc.world.grid is not None
    ws = sc.world.workspace
    assert (ws.width_m, ws.height_m) == pytest.approx((12.0, 8.0))


def bad(change):
    doc = copy.deepcopy(BASE)
    change(doc)
    return doc


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda d: d.update(colour="red"), "unknown field"),
        (lambda d: d["robots"][0].update(speed=1), "unknown field"),
        (lambda d: d["robots"][0]["route"].update(waypoints_m=[[2, 5], [20, 5]]), "outside the workspace"),
        (lambda d: d["robots"][0]["route"].update(waypoints_m=[[2, 5], [2, 5]]), "route"),
        (
            lambda d: d["robots"][0]["route"].update(
                stroke={"pad": {"width": 1, "height": 1}, "samples": []}
            ),
            "exactly one",
        ),
        (
            lambda d: d.update(obstacles={"circles": [{"center_m": [2.2, 5], "radius_m": 0.5}]}),
            "overlaps an obstacle",
        ),
        (lambda d: d["robots"].append(copy.deepcopy(d["robots"][0])), "unique"),
        (lambda d: d.update(duration_s=0), "duration_s"),
        (lambda d: d.update(tracker={"dt_s": -1}), "dt_s"),
        (lambda d: d.update(tracker={"warp": 1}), "unknown field"),
        (lambda d: d.update(tracker={"shield": {"grid": 8}}), "scenario.tracker.shield: grid must be odd"),
        (lambda d: d.update(tracker={"shield": {"warp": 1}}), "unknown field"),
        (lambda d: d["robots"][0].update(preset="roomba"), "unknown robot preset"),
        (lambda d: d["robots"][0].update(overrides={"max_torque_n_m": -3}), "max_torque_n_m"),
        (lambda d: d.update(map="nope.yaml"), "exactly one of workspace or map"),
        (lambda d: d.update(mode="quantum"), "mode"),
        (lambda d: d.update(obstacles={"moving": [{"radius_m": 0.3}]}), "moving obstacle"),
    ],
)
def test_bad_scenarios_get_a_clear_error(change, match):
    doc = bad(change)
    with pytest.raises(FormatError, match=match):
        parse_scenario(doc).build()


def test_a_scenario_sets_the_shields_knobs_under_the_tracker():
    doc = copy.deepcopy(BASE)
    doc["tracker"] = {"shield": {"turn_s": 0.0, "escape_switch_steps": [2, 8]}}
    shield = parse_scenario(doc).tracker.shield
    assert (shield.turn_s, shield.escape_switch_steps, shield.grid) == (0.0, (2, 8), 9)


def test_a_scenario_reads_its_strokes_through_the_one_euro_filter_when_asked():
    doc = copy.deepcopy(BASE)
    assert parse_scenario(doc).planning.touch_filter is None
    doc["planning"] = {"touch_filter": {"beta": 10.0}}
    assert parse_scenario(doc).planning.touch_filter == OneEuro(beta=10.0)
    doc["planning"] = {"touch_filter": {"beta": -1.0}}
    with pytest.raises(FormatError, match=r"scenario\.planning\.touch_filter: beta"):
        parse_scenario(doc)


def test_an_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(FormatError, match="fig9_kinematic"):
        resolve("no_such_scenario")


def test_late_routes_start_on_time():
    doc = bad(lambda d: d["robots"][0]["route"].update(start_s=1.0))
    sc = parse_scenario(doc)
    sim = sc.build()
    assert not sim.plans
    sc.run(sim)
    route = [e for e in sim.events if e.kind == "route"]
    assert route and route[0].time_s == pytest.approx(1.0)


def _leaves(doc, path=()):
    """Every (path, value) of the numbers, strings and booleans in a JSON document."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _leaves(v, (*path, i))
    else:
        yield path, doc


def _set(doc, path, value):
    for key in path[:-1]:
        if not isinstance(doc, dict | list) or (isinstance(doc, dict) and key not in doc):
            return  # an earlier mutation removed or replaced it
        if isinstance(doc, list) and not (isinstance(key, int) and key < len(doc)):
            return
        doc = doc[key]
    if isinstance(doc, dict) and value is _DELETE:
        doc.pop(path[-1], None)
    elif value is not _DELETE and (isinstance(doc, dict) or (isinstance(doc, list) and path[-1] < len(doc))):
        doc[path[-1]] = value


_DELETE = object()
_FIG11 = json.loads(resolve("fig11_moving_obstacle").read_text())
_FIG11_LEAVES = list(_leaves(_FIG11))


@given(
    st.lists(
        st.tuples(
            st.sampled_from(range(len(_FIG11_LEAVES))),
            st.one_of(
                st.floats(allow_nan=True, allow_infinity=True),
                st.sampled_from([0, -1, 1e308, -1e308, 1e-320, True, None, "", "x", [], {}, [1.0], _DELETE]),
            ),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_a_mutated_scenario_runs_or_is_refused_clearly(mutations):
    """Hostile scenario files (issue 7 §1): any of the shipped fig11 scenario's values replaced by NaN,
    infinities, huge, tiny, negative, wrong types, or deleted. Either a FormatError naming the problem,
    or a simulation whose first 40 ticks stay finite."""
    from fingerdrive.errors import FingerdriveError

    doc = copy.deepcopy(_FIG11)
    for index, value in mutations:
        _set(doc, _FIG11_LEAVES[index][0], value)
    try:
        scenario = parse_scenario(doc)
        sim = scenario.build()
    except FingerdriveError as exc:
        event(f"refused: {type(exc).__name__}")
        assert str(exc)  # noqa: PT017 (hypothesis: either outcome is allowed, the message must exist)
        return
    event("ran")
    for _ in range(40):
        sim.step()
    assert np.isfinite(sim.plant.positions_m()).all()
    assert np.isfinite(sim.plant.heading_rad).all()
