# Install rules and the Debian package (docs/install.md).
#   cmake --build build && (cd build && cpack -G DEB)   ->  build/milltwin_<version>_amd64.deb
# The layout is Debian's: binaries in <prefix>/bin (the package's prefix is /usr), data in
# <prefix>/share/milltwin, and, at absolute paths, the units (/lib/systemd/system), the
# sysusers.d entry (/usr/lib/sysusers.d) and the settings (/etc/milltwin). The units name
# /usr/bin/milltwind: they are meant for the package.
include(GNUInstallDirs)

# `install` and cpack use what is built, without rebuilding everything (tests included).
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)

install(TARGETS milltwin milltwind RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(FILES daemon/milltwind.service daemon/milltwind@.service DESTINATION /lib/systemd/system)
install(FILES deploy/sysusers-milltwin.conf DESTINATION /usr/lib/sysusers.d RENAME milltwin.conf)
install(FILES deploy/etc/milltwind.toml configs/milltwin.toml DESTINATION /etc/milltwin)

set(_share ${CMAKE_INSTALL_DATADIR}/milltwin)
install(DIRECTORY configs/mills configs/experiments DESTINATION ${_share} FILES_MATCHING PATTERN "*.toml")
install(DIRECTORY data/bursts data/formats DESTINATION ${_share}/data)
install(DIRECTORY deploy/prometheus deploy/grafana DESTINATION ${_share})
install(FILES configs/milltwind.toml DESTINATION ${_share}/examples RENAME milltwind-simulate.toml)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME milltwin)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "milltwin")
set(CPACK_PACKAGE_CONTACT "milltwin maintainers <milltwin@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "ball-mill drive monitoring and DEM twin: milltwin (CLI) and milltwind (daemon)")
set(CPACK_PACKAGE_DESCRIPTION
    "Watches a ball mill's motor drive (speed, torque, power over Modbus), stores it in SQLite, computes milling-progress indicators and the milling dose, serves them over HTTP and Prometheus, and keeps a discrete element twin of the mill.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # milltwin_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)   # Depends: from the binaries' libraries (dpkg-shlibdeps)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd | systemd-standalone-sysusers | adduser")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "prometheus, sqlite3")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles ${PROJECT_SOURCE_DIR}/deploy/debian/postinst
    ${PROJECT_SOURCE_DIR}/deploy/debian/prerm ${PROJECT_SOURCE_DIR}/deploy/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
