"""``spinewalk explore``: a local web app (Panel, on a Bokeh server; its JavaScript is served from
the installed packages, so it needs no internet) to design a walker and see it walk, open sweep
stores and click their cells, find a design's limit cycle, compare two designs and export one
(docs/explore.md).

- :mod:`.form`: the parameter form, generated from the pydantic models;
- :mod:`.runner`: runs in a worker process, cut off at a time limit;
- :mod:`.walker`: the animated walker and its linked traces (Bokeh);
- :mod:`.report`: the summary, the comparison, TOML and the command line as text;
- :mod:`.study`: the sweep-store maps; :mod:`.gait`: the limit cycle and its multipliers;
- :mod:`.app`: the page of one session and :func:`serve`.
"""

from .app import Explorer, make_app, serve
from .runner import RunFailed, Runner, RunTimeout
