"""The interactive editor (``vdanim edit``): the paper's system in the browser — marks
dragged onto the sketch from where the model puts them, the camera recovered and corrected by
hand, Algorithm 1 live while a mark moves, joints dragged in 3D by IK, mesh points dragged by
DFFD, skeleton and lattice tools, the view sphere orbited live, the timeline played and
rendered — every edit saved in the project folder under its write lock, undoable.

The package (app layer; the handlers call the stage engine and the project, no geometry of
their own): :mod:`~vdanim.editor.app` (the server and :func:`serve`),
:mod:`~vdanim.editor.security` (token, Host check, body limit), :mod:`~vdanim.editor.api`
(the endpoints), :mod:`~vdanim.editor.session` (the open project, its warm state, edits),
:mod:`~vdanim.editor.history` (undo and redo), :mod:`~vdanim.editor.ops` (marks, camera,
pose, deformation), :mod:`~vdanim.editor.tools` (skeleton and lattice tools),
:mod:`~vdanim.editor.shot` (view sphere, timeline, render job), :mod:`~vdanim.editor.views`
(what the page is sent) and :mod:`~vdanim.editor.binary` (float32 replies). The page is the
TypeScript package ``web/editor``, built into ``static/``. See ``docs/editor.md``.
"""

from vdanim.editor.app import DEFAULT_PORT, STATIC_DIR, create_app, serve, static_ready
from vdanim.editor.session import Session

__all__ = ["serve", "create_app", "Session", "STATIC_DIR", "DEFAULT_PORT", "static_ready"]
