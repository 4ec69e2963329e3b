"""Interactive posing in the browser: drag a character's hands and head, pin
them, and the learned prior poses the rest (``gplvm-ik pose``).

``session`` holds what one connection knows and does (pins, the IKStream,
keyframes and their path, message validation) and needs no web library;
``server`` carries it over HTTP and WebSockets with aiohttp, the optional
extra ``pip install gplvm_ik[pose]``. The page (``page.html``, ``pose.js``)
is served from the package and shares the report's 3D scene
(``gplvm_ik/report/scene.js``).
"""

from gplvm_ik.pose.session import MessageError, PoseModel, PoseSession, path_goals

__all__ = ["MessageError", "PoseModel", "PoseSession", "path_goals"]
