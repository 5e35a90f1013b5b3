"""sim: see comms/native.py for the compiled twins of some of its modules."""

from comms.native import activate

activate(__name__, __path__)
