"""The vehicle's stored mission, fence and rally lists; they survive a restart."""

from __future__ import annotations

import json
from pathlib import Path

from mission.items import MissionItem, MissionType
from params.atomic import atomic_write_text


class MissionStoreError(ValueError):
    pass


class MissionStore:
    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._lists: dict[MissionType, list[MissionItem]] = {t: [] for t in MissionType}
        if path is not None and path.exists():
            self._load(path)

    def get(self, mission_type: MissionType) -> list[MissionItem]:
        return list(self._lists[mission_type])

    def replace(self, mission_type: MissionType, items: list[MissionItem]) -> None:
        self._lists[mission_type] = list(items)
        self._save()

    def _save(self) -> None:
        if self.path is None:
            return
        doc = {t.name.lower(): [i.to_dict() for i in items] for t, items in self._lists.items()}
        atomic_write_text(self.path, json.dumps(doc, indent=1) + "\n")

    def _load(self, path: Path) -> None:
        try:
            doc = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise MissionStoreError(f"{path}:{e.lineno}: {e.msg}") from None
        for t in MissionType:
            try:
                self._lists[t] = [MissionItem.from_dict(d) for d in doc.get(t.name.lower(), [])]
            except (KeyError, TypeError) as e:
                raise MissionStoreError(f"{path}: bad {t.name.lower()} item: {e}") from None
