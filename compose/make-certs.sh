#!/usr/bin/env bash
# Make the test PKI for Zenoh mutual TLS: a CA, the router's certificate (CN "router", SANs for
# the compose host name, localhost and the addresses given), and one client certificate per stack
# service whose common name is the service name (the router's access control matches on it).
#   compose/make-certs.sh OUT_DIR [IP ...]
# Private keys are written mode 0600. For a real deployment use your own CA; never commit keys.
set -euo pipefail
out=${1:?usage: make-certs.sh OUT_DIR [IP ...]}; shift
mkdir -p "$out"; cd "$out"
umask 077
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 365 \
  -subj "/CN=ftc-stack test CA" -keyout ca.key -out ca.pem 2>/dev/null
san="DNS:router,DNS:localhost,IP:127.0.0.1"
for ip in "$@"; do san="$san,IP:$ip"; done
issue() {   # name, extensions
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -subj "/CN=$1" \
    -keyout "$1.key" -out "$1.csr" 2>/dev/null
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 365 \
    -extfile <(printf '%s\n' "$2") -out "$1.pem" 2>/dev/null
  rm "$1.csr"
}
issue router "subjectAltName=$san
extendedKeyUsage=serverAuth,clientAuth"
for name in plant fcc detector ground_station campaign; do
  issue "$name" "subjectAltName=DNS:$name
extendedKeyUsage=clientAuth,serverAuth"
done
chmod 0644 ./*.pem
echo "certificates in $out: ca.pem, router.pem/.key, {plant,fcc,detector,ground_station,campaign}.pem/.key"
