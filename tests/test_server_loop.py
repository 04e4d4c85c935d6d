"""The 200 Hz loop in a process of its own (``fingerdrive.server.loop``), without a web server."""

import functools
import os
import signal
import time

import pytest

from fingerdrive.errors import FingerdriveError, ParameterError
from fingerdrive.io.scenario import load_scenario
from fingerdrive.online.tracker import Status
from fingerdrive.server.loop import LoopProcess, LoopStoppedError
from fingerdrive.server.protocol import Control, StrokeMessage
from fingerdrive.server.session import Session

pytestmark = pytest.mark.slow


def stroke(y_px: float = 400.0) -> StrokeMessage:
    # 750 x 500 px canvas, 50 px per metre; r1 stands at (1.5, 2.0) m.
    samples = tuple((75.0 + 15.0 * i, y_px, 0.01 * i) for i in range(60))
    return StrokeMessage(samples=samples, width=750.0, height=500.0, robots=("r1",), pointer="touch")


@pytest.fixture
def loop():
    process = LoopProcess(functools.partial(Session, load_scenario("serve_default")), "none")
    process.start()
    yield process
    process.close()


def test_the_loop_steps_its_session_in_another_process_and_answers_requests(loop):
    assert loop.pid != os.getpid() and loop.policy == "normal priority"
    assert loop.headline.startswith("3 robots (r1, r2, r3)")
    view = loop.call(Session.snapshot)
    before = view.poses["r1"]
    loop.call(Session.start, Session.plan_stroke(stroke(), view), stroke())
    deadline = time.monotonic() + 5.0
    while loop.call(Session.snapshot).poses["r1"][0] < before[0] + 0.2:  # it drives, over there
        assert time.monotonic() < deadline, "r1 never moved"
        time.sleep(0.05)
    # An exception raised over there comes back as itself.
    with pytest.raises(FingerdriveError, match="no route to undo"):
        loop.call(Session.control, Control("undo", "r2"))


def test_closing_the_loop_stops_every_robot_and_ends_its_process(loop):
    loop.call(Session.start, Session.plan_stroke(stroke(), loop.call(Session.snapshot)), stroke())
    state = functools.partial(Session.state_message, with_paths=False)
    assert loop.call(state)["robots"][0]["status"] in (Status.FOLLOWING, Status.AVOIDING)
    loop.close()
    assert loop.process.exitcode == 0
    with pytest.raises(LoopStoppedError, match="stopped"):
        loop.call(Session.snapshot)


def test_a_killed_loop_makes_every_request_fail_clearly(loop):
    os.kill(loop.pid, signal.SIGKILL)
    loop.process.join(5)
    with pytest.raises(LoopStoppedError, match="has ended"):
        loop.call(Session.snapshot)
    with pytest.raises(LoopStoppedError, match="nothing can be commanded"):
        loop.call(Session.snapshot)


def test_a_session_that_cannot_be_built_is_an_error_at_start():
    process = LoopProcess(functools.partial(load_scenario, "no_such_scenario"), "none")
    with pytest.raises(FingerdriveError, match=r"the session could not be built: .*no_such_scenario"):
        process.start()
    process.close()


def test_a_builder_that_cannot_reach_the_loops_process_is_refused_clearly():
    scenario = load_scenario("serve_default")
    process = LoopProcess(lambda: Session(scenario), "none")
    with pytest.raises(ParameterError, match="must pickle"):
        process.start()
