"""Files: project JSON, point CSV, image loading. No Qt."""
