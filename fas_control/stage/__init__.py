"""The stage: a control surface in the browser (`fas-control live --stage PORT`), docs/stage.md."""
