"""Interactive episode replays: a compact trace (``trace``) and the one-file HTML page that
plays it in a browser (``page``)."""
