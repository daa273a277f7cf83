"""The end of a run on a real loopback Zenoh bus (in-process sessions): the plant leaves last, and a
consumer whose plant left without an end of run it saw ends its run by itself instead of waiting."""

import logging
import threading
import time

import pytest

from detector_service.node import DetectorNode
from ftc_bus import messages
from ftc_bus import node as node_mod
from ftc_bus import session
from ftc_bus.node import BusNode
from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import free_loopback_port
from plant_service import node as plant_node_mod
from plant_service.trim import model_for, operating_point

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)


def until(condition, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture
def hub():
    return f"tcp/127.0.0.1:{free_loopback_port()}"


def node(service, hub, is_hub=False):
    return BusNode(service, 1, messages.SERVICE_COMPONENTS[service], session.embedded(is_hub, hub),
                   accept_system_ids={1, 255})


def test_a_detector_ends_its_run_when_the_plant_left_without_an_end_of_run(hub, monkeypatch):
    monkeypatch.setattr(node_mod, "PLANT_GONE_S", 0.5)
    plant = node("plant", hub, is_hub=True)
    detector_bus = node("detector", hub)
    try:
        detector = DetectorNode(SC.detector_node_config(), operating_point(model_for(SC.plant_config())), detector_bus)
        detector_bus.watch_plant(1)
        plant.declare_alive()
        assert until(lambda: detector_bus._plant_gone_since[1][0] is None), "the plant's token never arrived"
        time.sleep(0.7)
        assert detector_bus.plant_gone(1) is None          # on the bus: however long, no reason to stop
        plant.close()                                        # gone, no FINISHED status ever sent
        result = {}
        runner = threading.Thread(target=lambda: result.setdefault("code", detector.run()), daemon=True)
        runner.start()
        runner.join(timeout=20)
        assert result.get("code") == 1, "the detector kept waiting for a plant that had left"
        assert "left" in detector_bus.plant_gone(1)
    finally:
        detector_bus.close()
        plant.close()


def test_a_plant_that_never_came_up_is_given_up_on(hub, monkeypatch):
    monkeypatch.setattr(node_mod, "PLANT_NEVER_UP_S", 0.3)
    fcc = node("fcc", hub, is_hub=True)
    try:
        fcc.watch_plant(1)
        assert fcc.plant_gone(1) is None
        assert until(lambda: fcc.plant_gone(1) is not None, 5.0)
        assert "did not come up" in fcc.plant_gone(1)
        assert fcc.plant_gone(2) is None                     # a vehicle not watched: never a reason
    finally:
        fcc.close()


def test_the_plant_leaves_after_the_others_have_left(hub, caplog):
    plant_bus = node("plant", hub, is_hub=True)
    fcc = node("fcc", hub)
    try:
        plant = plant_node_mod.PlantNode(SC.plant_node_config(), plant_bus)
        plant_bus.declare_alive()
        fcc.declare_alive()
        assert until(lambda: "fcc" in plant._alive)
        left = threading.Event()
        leaving = threading.Thread(target=lambda: (plant._leave_last(), left.set()), daemon=True)
        with caplog.at_level(logging.WARNING, logger="plant"):
            leaving.start()
            assert not left.wait(1.0), "the plant left while the FCC was still on the bus"
            fcc.close()
            assert left.wait(plant_node_mod.LEAVE_LAST_S + 2)
        assert "leaving before" not in caplog.text          # it left because the FCC had, not at the limit
    finally:
        fcc.close()
        plant_bus.close()
