"""The interactive run page: :mod:`.page` (the data and the HTML: Plotly inlined from its
Python package, the glue ``view.js``), :mod:`.server` (the standard library's HTTP server:
the page, a live run's event stream and its Stop, loopback unless a token is used) and
:mod:`.live` (a running master's rows, decimated, for live pages)."""
