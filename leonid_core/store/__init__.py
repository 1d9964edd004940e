"""The artefact store: keys, committed artefacts, code versions."""
