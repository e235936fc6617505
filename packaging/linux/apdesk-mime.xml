<?xml version="1.0" encoding="UTF-8"?>
<!-- Shared MIME-info entry for apdesk project files (*.apdesk.json).
     Install: see packaging/README.md (xdg-mime install, or copy into
     ~/.local/share/mime/packages/ and run update-mime-database ~/.local/share/mime). -->
<mime-info xmlns="http://www.freedesktop.org/standards/shared-mime-info">
  <mime-type type="application/x-apdesk-project">
    <comment>apdesk photogrammetry project</comment>
    <sub-class-of type="application/json"/>
    <generic-icon name="application-json"/>
    <icon name="apdesk"/>
    <!-- a longer glob than *.json, so it wins over plain JSON by the spec's longest-glob rule -->
    <glob pattern="*.apdesk.json" weight="60"/>
    <!-- a saved project starts with {"format": "apdesk-project" (apdesk/io/project_file.py) -->
    <magic priority="60">
      <match type="string" value="&quot;apdesk-project&quot;" offset="0:64"/>
    </magic>
  </mime-type>
</mime-info>
