"""Detector service: the adaptive damage detectors of dissertation chapter 11, decision logic, node."""
