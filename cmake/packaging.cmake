# Install rules (docs/install.md). The Debian package is built by debian/ with debhelper
# (`dpkg-buildpackage -b`, or scripts/deb.sh); this file only says where things go.
# Every destination is relative to the install prefix, so `cmake --install build --prefix DIR`
# writes inside DIR only: binaries in DIR/bin, data in DIR/share/milltwin, the units in
# DIR/lib/systemd/system, the sysusers.d entry in DIR/lib/sysusers.d and the settings in
# DIR/etc/milltwin. debhelper passes CMAKE_INSTALL_SYSCONFDIR=/etc, and debian/rules puts
# the units into /lib/systemd/system (Debian 12's place). The units name /usr/bin/milltwind:
# they are meant for the package.
include(GNUInstallDirs)

# `install` uses what is built, without rebuilding everything (tests included).
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)

set(MILLTWIN_SYSTEMD_UNITDIR "lib/systemd/system" CACHE STRING "where the systemd units go (relative: under the prefix)")

install(TARGETS milltwin milltwind RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(FILES daemon/milltwind.service daemon/milltwind@.service DESTINATION ${MILLTWIN_SYSTEMD_UNITDIR})
install(FILES debian/milltwin.sysusers DESTINATION lib/sysusers.d RENAME milltwin.conf)  # the package: dh_installsysusers
install(FILES deploy/etc/milltwind.toml configs/milltwin.toml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/milltwin)

set(_share ${CMAKE_INSTALL_DATADIR}/milltwin)
install(DIRECTORY configs/mills configs/experiments DESTINATION ${_share} FILES_MATCHING PATTERN "*.toml")
install(DIRECTORY data/bursts data/formats DESTINATION ${_share}/data)
install(DIRECTORY deploy/prometheus deploy/grafana DESTINATION ${_share})
# The simulator example, installed one folder below the mill files: its twin path
# ("mills/…", relative to the file) becomes "../mills/…", so it passes its own
# --check-config where it is installed.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/configs/milltwind.toml)
file(READ ${PROJECT_SOURCE_DIR}/configs/milltwind.toml _example)
string(REPLACE "config = \"mills/" "config = \"../mills/" _example "${_example}")
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/packaging/milltwind-simulate.toml CONTENT "${_example}")
install(FILES ${PROJECT_BINARY_DIR}/packaging/milltwind-simulate.toml DESTINATION ${_share}/examples)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
