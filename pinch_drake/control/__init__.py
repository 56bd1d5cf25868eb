from pinch_drake.control.pinch_controller import PinchController, controller_torques

__all__ = ["PinchController", "controller_torques"]
