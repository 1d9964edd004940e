"""Credentials, resolved in the orchestration layer (never flow/task parameters, artefact
params, logs or error messages): the Space-Track login for :class:`leonid_core.io.spacetrack.SpaceTrackSource`.

Order: the environment (``SPACETRACK_USERNAME`` / ``SPACETRACK_PASSWORD``, both set), else --
when a Prefect API is configured (``PREFECT_API_URL`` or the active profile; flows run by
``leonid`` export the temporary server's) -- a Prefect ``Secret`` block named
``spacetrack-credentials`` holding ``{"username": ..., "password": ...}``. Without an API no
server is started just to look for a block. Create the block once on the server the flows use::

    from prefect.blocks.system import Secret
    Secret(value={"username": "me@example.org", "password": "..."}).save("spacetrack-credentials")

:func:`spacetrack_credentials` is a *getter*: the source calls it only when it sends its first
request, so a run served from the cache needs no credentials.
"""

from __future__ import annotations

import logging

from leonid_core.io.spacetrack import (
    ENV_PASSWORD,
    ENV_USERNAME,
    SpaceTrackCredentials,
    SpaceTrackCredentialsError,
    credentials_from_env,
    resolve_credentials,
)

SPACETRACK_SECRET_BLOCK = "spacetrack-credentials"

log = logging.getLogger("leonid")


def _secret_value(block_name: str):
    """The value of a Prefect Secret block, or None when there is no such block / no API."""
    from flows.runtime import configured_api_url

    if not configured_api_url():
        return None
    try:
        from prefect.blocks.system import Secret

        return Secret.load(block_name).get()
    except ValueError:  # no such block
        return None
    except Exception as exc:  # noqa: BLE001 - API unreachable: the caller reports "not configured"
        log.debug("Prefect Secret block %s unavailable (%s)", block_name, type(exc).__name__)
        return None


def spacetrack_credentials() -> SpaceTrackCredentials:
    """The Space-Track login (order in the module docstring); SpaceTrackCredentialsError naming
    where it was looked for -- never the values."""
    try:
        return credentials_from_env()
    except SpaceTrackCredentialsError:
        pass
    value = _secret_value(SPACETRACK_SECRET_BLOCK)
    if value is None:
        raise SpaceTrackCredentialsError(
            f"Space-Track credentials not configured: set {ENV_USERNAME} and {ENV_PASSWORD}, or save a "
            f"Prefect Secret block {SPACETRACK_SECRET_BLOCK!r} with 'username' and 'password' on the "
            "Prefect API the flows use"
        )
    return resolve_credentials(lambda: value)
