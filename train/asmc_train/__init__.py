"""asmc-train: the method's state detector (YOLO + StateVec + SupCon) trained from an `asmc build`."""

from .offline import prepare_environment

prepare_environment()  # before any module of this package imports ultralytics

__version__ = "0.1.0"
