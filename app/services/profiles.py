"""Energy profile use cases. The paper's profiles (seeded by a migration) are shared by every
tenant and read-only; the others belong to one tenant, and another tenant's are unknown (404).
A profile named by a queued or running mission cannot be deleted."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy.engine import Engine
from sqlmodel import Session

from app.db import repository as repo
from app.db.engine import read_scope, session_scope
from app.db.models import Profile, utcnow
from app.planner import EnergyProfile, InvalidProfileError, parse_profile
from app.services.errors import ConflictError, NotFoundError


@dataclass(frozen=True)
class StoredProfile:
    profile: EnergyProfile
    read_only: bool


def _stored(row: Profile) -> StoredProfile:
    return StoredProfile(parse_profile(row.document), read_only=row.builtin)


def _load(session: Session, tenant: str, name: str, *, for_update: bool = False) -> Profile:
    row = repo.get_profile(session, tenant, name, for_update=for_update)
    if row is None:
        raise NotFoundError(f"no energy profile named {name!r}")
    return row


def _writable(row: Profile) -> Profile:
    if row.builtin:
        raise ConflictError(f"profile {row.name!r} is one of the paper's profiles and is read-only")
    return row


def list_profiles(engine: Engine, tenant: str) -> list[StoredProfile]:
    """The built-in profiles and the tenant's own."""
    with read_scope(engine) as session:
        return [_stored(row) for row in repo.list_profiles(session, tenant)]


def get_profile(engine: Engine, tenant: str, name: str) -> StoredProfile:
    with read_scope(engine) as session:
        return _stored(_load(session, tenant, name))


def create_profile(engine: Engine, tenant: str, body: object) -> StoredProfile:
    profile = parse_profile(body)
    with session_scope(engine) as session:
        if repo.get_profile(session, tenant, profile.name) is not None:
            raise ConflictError(f"a profile named {profile.name!r} exists; PUT replaces it")
        repo.add_profile(
            session, Profile(tenant=tenant, name=profile.name, document=profile.model_dump(mode="json"))
        )
    return StoredProfile(profile, read_only=False)


def put_profile(engine: Engine, tenant: str, name: str, body: object) -> tuple[StoredProfile, bool]:
    """Create or replace the tenant's custom profile ``name``; True when it was created. Missions
    already accepted keep the profile as it was when they were accepted."""
    profile = parse_profile(body)
    if profile.name != name:
        raise InvalidProfileError.single(
            ("name",), f"must equal the name in the URL ({name!r}), got {profile.name!r}"
        )
    document = profile.model_dump(mode="json")
    with session_scope(engine) as session:
        row = repo.get_profile(session, tenant, name, for_update=True)
        if row is None:
            repo.add_profile(session, Profile(tenant=tenant, name=name, document=document))
            created = True
        else:
            _writable(row)
            row.document = document
            row.updated_at = utcnow()
            session.add(row)
            created = False
    return StoredProfile(profile, read_only=False), created


def delete_profile(engine: Engine, tenant: str, name: str) -> None:
    with session_scope(engine) as session:
        row = _writable(_load(session, tenant, name, for_update=True))
        if repo.profile_in_use(session, tenant, name):
            raise ConflictError(
                f"profile {name!r} is used by a queued or running mission; delete it when they end"
            )
        repo.delete_profile(session, row)
