"""viz layer: meshcat replays (live or static pages) and the matplotlib figures of jumps.

Modules: `source` (the robot of a result, from its metadata), `series` (what is drawn: saved
series or computed from q and v), `scene` (the meshcat scene and animation), `recorder` (a
server-less meshcat window that writes static pages), `replay` (write_html, LiveReplay),
`plots` (jump and comparison figures), `kinematic_jump` (an OLYMPUS preview motion for tests and demos).
"""
