"""Fleet aggregate: robots and their deployments on sites.

get_or_create_robot(name, kind="sim") -> RobotPublic;  list_robots()
start_deployment(robot_id, site_id, note=None) -> DeploymentPublic;  end_deployment(id)
"""

from __future__ import annotations

import logging

from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, select

from storage.database import Database, NotFoundError
from storage.models import (
    Deployment,
    DeploymentPublic,
    Robot,
    RobotPublic,
    utcnow,
)
from storage.site_repo import _revision

log = logging.getLogger(__name__)


class FleetRepo(Database):
    """Robots and deployments."""

    # -- robots and deployments ----------------------------------------------------
    def get_or_create_robot(self, name: str, kind: str = "sim") -> RobotPublic:
        def tx(s: Session) -> RobotPublic:
            r = s.exec(select(Robot).where(Robot.name == name)).first()
            if r is None:
                r = Robot(name=name, kind=kind)
            r.last_seen_at = utcnow()
            s.add(r)
            s.flush()
            return RobotPublic.model_validate(r)

        try:
            return self._write(tx)
        except IntegrityError:
            return self._write(tx)

    def list_robots(self) -> list[RobotPublic]:
        with self._read() as s:
            return [
                RobotPublic.model_validate(r) for r in s.exec(select(Robot).order_by(col(Robot.id)))
            ]

    def start_deployment(
        self, robot_id: int, site_id: int, note: str | None = None
    ) -> DeploymentPublic:
        def tx(s: Session) -> DeploymentPublic:
            if s.get(Robot, robot_id) is None:
                raise NotFoundError(f"robot {robot_id} not found")
            rev = _revision(s, site_id, None)
            if rev is None or rev.id is None:
                raise NotFoundError(f"site {site_id} not found")
            d = Deployment(robot_id=robot_id, site_id=site_id, revision_id=rev.id, note=note)
            s.add(d)
            s.flush()
            return DeploymentPublic.model_validate(d)

        return self._write(tx)

    def end_deployment(self, deployment_id: int) -> DeploymentPublic:
        def tx(s: Session) -> DeploymentPublic:
            d = s.get(Deployment, deployment_id)
            if d is None:
                raise NotFoundError(f"deployment {deployment_id} not found")
            if d.ended_at is None:
                d.ended_at = utcnow()
                s.add(d)
                s.flush()
            return DeploymentPublic.model_validate(d)

        return self._write(tx)
