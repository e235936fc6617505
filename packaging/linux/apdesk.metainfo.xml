<?xml version="1.0" encoding="UTF-8"?>
<!-- AppStream metadata of the desktop application; install as
     /usr/share/metainfo/io.github.apdesk.apdesk.metainfo.xml beside /usr/share/applications/apdesk.desktop.
     The id is a reverse domain name as AppStream asks; change it with the project's real home.
     Check: appstreamcli validate (with the no-net option) packaging/linux/apdesk.metainfo.xml -->
<component type="desktop-application">
  <id>io.github.apdesk.apdesk</id>
  <metadata_license>CC0-1.0</metadata_license>
  <project_license>MIT AND CC-BY-3.0</project_license>
  <name>apdesk</name>
  <summary>Measure stereo photographs and solve their projective geometry</summary>
  <developer_name>apdesk developers</developer_name>
  <description>
    <p>
      apdesk is a desktop measurement workspace for algebro-projective photogrammetry after
      G. Brandstätter (1996). Measure homologous points on a pair of photographs, and the projective
      correlation, the epipoles and the relative orientation are solved live as you click.
    </p>
    <ul>
      <li>Epipolar lines, a loupe and mis-click flags while measuring</li>
      <li>Undo, autosave and crash recovery</li>
      <li>Rectified images, dense models and reports from the same headless code as the apdesk command</li>
    </ul>
    <p>
      The bundled demonstration photographs (Merton College I, Visual Geometry Group, University of Oxford)
      are licensed under CC BY 3.0.
    </p>
  </description>
  <launchable type="desktop-id">apdesk.desktop</launchable>
  <provides>
    <binary>apdesk</binary>
    <binary>apdesk-gui</binary>
    <mediatype>application/x-apdesk-project</mediatype>
  </provides>
  <categories>
    <category>Science</category>
    <category>Geoscience</category>
  </categories>
  <keywords>
    <keyword>photogrammetry</keyword>
    <keyword>stereo</keyword>
    <keyword>epipolar</keyword>
    <keyword>orientation</keyword>
  </keywords>
  <content_rating type="oars-1.1"/>
  <releases>
    <release version="0.1.0" date="2026-12-16"/>
  </releases>
</component>
