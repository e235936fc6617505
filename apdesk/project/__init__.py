"""The document: points, roles, images, settings, the solved state. No Qt."""

from apdesk.project.model import BASIC_ROLES, Point, Project, ProjectError

__all__ = ["BASIC_ROLES", "Point", "Project", "ProjectError"]
