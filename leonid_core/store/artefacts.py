"""The artefact store's public names in one import (the store is split by concept:
:mod:`~leonid_core.store.keys` canonical parameters and keys, :mod:`~leonid_core.store.artefact_store`
the committed artefacts, :mod:`~leonid_core.store.steps` cached steps and run counts,
:mod:`~leonid_core.store.code_versions` stage code versions)."""

from leonid_core.store.artefact_store import (
    ARTEFACTS_ENV,
    ArtefactNotFoundError,
    ArtefactStore,
    ArtefactWriter,
    default_root,
)
from leonid_core.store.keys import CredentialInParamsError, canonical, canonical_json, file_fingerprint, make_key
from leonid_core.store.steps import RunCounter, StepResult, cached_step

__all__ = [
    "ARTEFACTS_ENV",
    "ArtefactNotFoundError",
    "ArtefactStore",
    "ArtefactWriter",
    "CredentialInParamsError",
    "RunCounter",
    "StepResult",
    "cached_step",
    "canonical",
    "canonical_json",
    "default_root",
    "file_fingerprint",
    "make_key",
]
