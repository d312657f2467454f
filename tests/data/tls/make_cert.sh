#!/bin/sh
# Writes the test server's self-signed certificate and key (tests/server/http_test.cpp): for
# localhost and 127.0.0.1, an EC P-256 key, valid for 100 years. Run here with Debian's openssl.
set -e
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 36500 \
  -subj "/CN=localhost" -addext "subjectAltName=DNS:localhost,IP:127.0.0.1" \
  -keyout localhost.key -out localhost.crt
# The same key encrypted (passphrase "secret"), which the server must refuse, never prompt for.
openssl pkey -in localhost.key -aes256 -passout pass:secret -out localhost.encrypted.key
