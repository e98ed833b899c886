#!/bin/sh
# Make the site's own certificate authority and the certificates of the Zenoh router and of
# each enrolled edge board / robot (mutual TLS: only holders of a certificate signed by this
# CA can join the router). Run it on a trusted machine; keep ca-key.pem offline.
#
#   deploy/tls/make-certs.sh DIR ROUTER_NAME [MEMBER ...]
#   deploy/tls/make-certs.sh /etc/gesture-teleop/tls router.example.org board-01 robot-husky-1
#
# ROUTER_NAME is the DNS name (or IP address) the members connect to; it goes into the
# router certificate's subjectAltName (with localhost and 127.0.0.1). Re-running keeps an
# existing CA and issues only the certificates that are missing. Enrol a new member later
# with the same command and the new name; revoke one by re-keying the CA (there is no CRL).
set -eu
[ $# -ge 2 ] || { echo "usage: $0 DIR ROUTER_NAME [MEMBER ...]" >&2; exit 2; }
dir=$1; router=$2; shift 2
mkdir -p "$dir" && cd "$dir"
umask 077
days_ca=3650; days=825
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
if [ ! -f ca.pem ]; then
  key ca-key.pem
  openssl req -x509 -new -key ca-key.pem -sha256 -days "$days_ca" -subj "/CN=gesture-teleop CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out ca.pem
fi
issue() {  # name extfile-lines
  name=$1; ext=$2
  [ -f "$name.pem" ] && return 0
  key "$name-key.pem"
  openssl req -new -key "$name-key.pem" -subj "/CN=$name" -out "$name.csr"
  printf '%b' "$ext" > "$name.ext"
  openssl x509 -req -in "$name.csr" -CA ca.pem -CAkey ca-key.pem -CAcreateserial -sha256 \
    -days "$days" -extfile "$name.ext" -out "$name.pem" 2>/dev/null
  rm -f "$name.csr" "$name.ext"
}
case $router in
  *[!0-9.]*) san="DNS:$router" ;;
  *) san="IP:$router" ;;
esac
issue router "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=$san,DNS:localhost,IP:127.0.0.1\n"
for member in "$@"; do
  issue "$member" "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=clientAuth\nsubjectAltName=DNS:$member\n"
done
chmod 0644 ca.pem ./*.pem 2>/dev/null || true
chmod 0600 ./*-key.pem
echo "CA and certificates in $PWD: ca.pem, router.pem${*:+, $(printf '%s.pem ' "$@")}"
