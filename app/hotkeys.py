"""The keyboard in the page: hold a key to drive, release it to stop.

viser 1.1 offers key bindings only as command-palette hotkeys (``gui.add_command(hotkey=...)``),
which fire on key-down and report no key-up: a hold and its release cannot be told from them.
So the page gets a small script (:func:`script_html`), run by an inline handler of an HTML
element (viser sets HTML content as ``innerHTML``, where ``<script>`` does not run but element
handlers do). It turns a key press into a press of the matching drive-pad button (a pointer-down
on it, so viser's own hold ticks start) and the key's release into that button's release and
click: the same messages, the same console code and the same dead-man as holding the button
with the mouse. Auto-repeat, keys typed into a field and keys with Ctrl/Alt/Meta are ignored;
a window blur releases every held key.

:data:`KEY_MAP` avoids the keys of viser's 3D camera (W A S D Q E and the arrows, which move
the view while held) and its command palette (Ctrl/Cmd+K).

The same script keeps the camera layout's view on the 3D viewer's rectangle (CSS variables
read by :func:`app.drive_view.layout_css`): the viewer's size depends on the panel's docking.
"""

from __future__ import annotations

import html
import json

from app.drive import PAD_BUTTONS

KEY_MAP = {
    "KeyI": "Forward",
    "KeyK": "Back",
    "KeyJ": "Left",
    "KeyL": "Right",
    "KeyU": "Up",
    "KeyO": "Down",
    "KeyT": "Pitch up",
    "KeyG": "Pitch down",
    "KeyF": "Yaw left",
    "KeyH": "Yaw right",
}
"""``KeyboardEvent.code`` → drive-pad button label (I/K J/L U/O with the right hand for
position, T/G F/H with the left for the heading: two sticks, as on a gamepad)."""

VIEWER_KEYS = frozenset(
    {"KeyW", "KeyA", "KeyS", "KeyD", "KeyQ", "KeyE", "ArrowUp", "ArrowDown", "ArrowLeft"}
    | {"ArrowRight"}
)
"""The keys viser's 3D camera moves with (its ``CAMERA_MOVEMENT_KEYS``): not ours."""

_SCRIPT = """
if (!window.__magcapKeys) {
  window.__magcapKeys = true;
  const map = %(map)s;
  const held = new Map();
  const find = (label) => [...document.querySelectorAll('button')]
    .find((b) => b.textContent.trim() === label);
  const typing = (t) => t && (t.isContentEditable || /^(INPUT|TEXTAREA|SELECT)$/.test(t.tagName));
  const fire = (b, type) => b.dispatchEvent(new PointerEvent(type, {bubbles: true,
    cancelable: true, button: 0, buttons: type === 'pointerdown' ? 1 : 0, pointerId: 1,
    pointerType: 'mouse', isPrimary: true}));
  const release = (code) => {
    const b = held.get(code);
    if (!b) return;
    held.delete(code);
    fire(b, 'pointerup');
    b.click();
  };
  document.addEventListener('keydown', (e) => {
    const label = map[e.code];
    if (!label || e.repeat || held.has(e.code) || e.ctrlKey || e.metaKey || e.altKey
        || typing(e.target)) return;
    const b = find(label);
    if (!b || b.disabled) return;
    e.preventDefault();
    held.set(e.code, b);
    fire(b, 'pointerdown');
  });
  document.addEventListener('keyup', (e) => release(e.code));
  window.addEventListener('blur', () => [...held.keys()].forEach(release));
  const place = () => {
    const c = document.querySelector('canvas[data-engine]');
    let box = c;
    for (let i = 0; i < 4 && box; i++) box = box.parentElement;
    if (!box) return;
    const r = box.getBoundingClientRect();
    if (r.width < 1) return;
    const s = document.documentElement.style;
    s.setProperty('--magcap-view-left', r.left + 'px');
    s.setProperty('--magcap-view-top', r.top + 'px');
    s.setProperty('--magcap-view-width', r.width + 'px');
    s.setProperty('--magcap-view-height', r.height + 'px');
  };
  place();
  setInterval(place, 500);
}
"""


def script_html() -> str:
    """The HTML element that installs the keyboard script once per page."""
    labels = {b.label for b in PAD_BUTTONS}
    missing = set(KEY_MAP.values()) - labels
    if missing or VIEWER_KEYS & set(KEY_MAP):
        # A programming error in the map itself, caught at start-up, not a user input.
        raise RuntimeError(f"bad key map: {missing or VIEWER_KEYS & set(KEY_MAP)}")
    script = _SCRIPT % {"map": json.dumps(KEY_MAP)}
    return (
        f'<img alt="" src="data:," style="display:none" id="magcap-hotkeys" '
        f'onerror="{html.escape(script, quote=True)}"/>'
    )


def key_map_markdown() -> str:
    """The key map as the panel's help shows it."""
    rows = " · ".join(f"**{code.removeprefix('Key')}** {label}" for code, label in KEY_MAP.items())
    return f"Keys (hold to drive): {rows}"


__all__ = ["KEY_MAP", "VIEWER_KEYS", "key_map_markdown", "script_html"]
