# Builds and installs Calor's C client library: the shared and static
# libraries, calor.h, calor.hpp, the Fortran module's source calor.f90, a
# pkg-config file and a CMake package (docs/clients.md).
#
#   make -C clients/c                      # build (cargo, release)
#   make -C clients/c install PREFIX=DIR   # install under DIR (default /usr/local)
#
# Variables: PREFIX, LIBDIR (PREFIX/lib), INCLUDEDIR (PREFIX/include),
# DATADIR (PREFIX/share), DESTDIR (staging root for packagers), CARGO,
# CARGO_TARGET_DIR (the repository's target/), CARGO_PACKAGES (what cargo
# builds: -p calor-client-c, the library alone; --workspace builds it with
# the daemon's dependency features, so that a target folder holding the
# daemon's release build recompiles only the library).

VERSION := 0.2.0
PREFIX ?= /usr/local
LIBDIR ?= $(PREFIX)/lib
INCLUDEDIR ?= $(PREFIX)/include
DATADIR ?= $(PREFIX)/share
CARGO ?= cargo
HERE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
CARGO_TARGET_DIR ?= $(abspath $(HERE)/../../target)
CARGO_PACKAGES ?= -p calor-client-c
BUILT := $(CARGO_TARGET_DIR)/release
STRIP ?= strip

.PHONY: all install uninstall

all:
	CARGO_TARGET_DIR=$(CARGO_TARGET_DIR) $(CARGO) build --release $(CARGO_PACKAGES) --manifest-path $(HERE)/../../Cargo.toml

install: all
	install -d $(DESTDIR)$(LIBDIR)/pkgconfig $(DESTDIR)$(LIBDIR)/cmake/Calor $(DESTDIR)$(INCLUDEDIR) \
	  $(DESTDIR)$(DATADIR)/calor/fortran
	install -m 755 $(BUILT)/libcalor_client.so $(DESTDIR)$(LIBDIR)/libcalor_client.so.$(VERSION)
	install -m 644 $(BUILT)/libcalor_client.a $(DESTDIR)$(LIBDIR)/libcalor_client.a
	$(STRIP) --strip-debug $(DESTDIR)$(LIBDIR)/libcalor_client.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libcalor_client.a
	ln -sf libcalor_client.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libcalor_client.so.0
	ln -sf libcalor_client.so.0 $(DESTDIR)$(LIBDIR)/libcalor_client.so
	install -m 644 $(HERE)/include/calor.h $(HERE)/include/calor.hpp $(DESTDIR)$(INCLUDEDIR)/
	install -m 644 $(HERE)/include/calor.f90 $(DESTDIR)$(DATADIR)/calor/fortran/
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@LIBDIR@|$(LIBDIR)|g' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|g' \
	  -e 's|@DATADIR@|$(DATADIR)|g' -e 's|@VERSION@|$(VERSION)|g' $(HERE)/cmake/calor.pc.in \
	  > $(DESTDIR)$(LIBDIR)/pkgconfig/calor.pc
	sed -e 's|@LIBDIR@|$(LIBDIR)|g' -e 's|@INCLUDEDIR@|$(INCLUDEDIR)|g' -e 's|@DATADIR@|$(DATADIR)|g' \
	  $(HERE)/cmake/CalorConfig.cmake.in > $(DESTDIR)$(LIBDIR)/cmake/Calor/CalorConfig.cmake
	sed -e 's|@VERSION@|$(VERSION)|g' $(HERE)/cmake/CalorConfigVersion.cmake.in \
	  > $(DESTDIR)$(LIBDIR)/cmake/Calor/CalorConfigVersion.cmake

uninstall:
	rm -f $(DESTDIR)$(LIBDIR)/libcalor_client.so* $(DESTDIR)$(LIBDIR)/libcalor_client.a \
	  $(DESTDIR)$(LIBDIR)/pkgconfig/calor.pc $(DESTDIR)$(INCLUDEDIR)/calor.h $(DESTDIR)$(INCLUDEDIR)/calor.hpp
	rm -rf $(DESTDIR)$(LIBDIR)/cmake/Calor $(DESTDIR)$(DATADIR)/calor/fortran
