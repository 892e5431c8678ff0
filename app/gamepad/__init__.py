"""The SDL game-controller node (``python -m app.gamepad``): sticks and triggers drive the
capsule through ``magcap/cmd/twist`` while the enabling button is held.

- :mod:`app.gamepad.mapping`: the mapping file (axes, buttons, dead zone, expo, speeds);
- :mod:`app.gamepad.device`: the controller, through SDL2 (pysdl2, pysdl2-dll);
- :mod:`app.gamepad.node`: inputs → twists, the lease, the E-STOP, the terminal's messages.
"""
