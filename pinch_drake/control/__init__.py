from pinch_drake.control.pinch_controller import PinchController

__all__ = ["PinchController"]
