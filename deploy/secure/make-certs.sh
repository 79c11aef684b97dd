#!/usr/bin/env bash
# Keys and certificates for one Harpia deployment (the secure profile, docs/security.md).
#
#   deploy/secure/make-certs.sh DIR [--days N] [--client NAME]... [ROUTER_NAME_OR_IP]...
#
# Makes in DIR: a CA (ca.key, ca.pem), a router certificate (router.key, router.pem) valid for
# 127.0.0.1, localhost and every ROUTER_NAME_OR_IP given, and one client certificate per service
# (<name>.key, <name>.pem, common name = the service name: the router's access-control rules
# match on it). Idempotent: a file that exists and is still right is kept; a leaf that no longer
# verifies against the CA, or a router certificate missing a requested name, is issued again.
# Prints one line per file: "made" or "kept". Exit 2 on bad arguments.
set -euo pipefail

SERVICES=(vehicle paths planning fault goals mission recorder operator launcher)
DAYS=825  # under the 825-day ceiling that TLS clients commonly enforce on leaf certificates

die() { echo "make-certs: error: $*" >&2; exit 2; }

[[ $# -ge 1 ]] || die "usage: make-certs.sh DIR [--days N] [--client NAME]... [ROUTER_NAME_OR_IP]..."
OUT=$1; shift
NAMES=()
CLIENTS=("${SERVICES[@]}")
while [[ $# -gt 0 ]]; do
  case $1 in
    --days) [[ ${2:-} =~ ^[0-9]{1,5}$ && $2 -gt 0 ]] || die "--days: a positive whole number of days"
            DAYS=$2; shift 2 ;;
    --client) [[ ${2:-} =~ ^[A-Za-z0-9_-]{1,64}$ ]] || die "--client ${2:-}: letters, digits, _ and - only"
              CLIENTS+=("$2"); shift 2 ;;
    -*) die "unknown option $1" ;;
    *) [[ $1 =~ ^[A-Za-z0-9.:-]{1,253}$ ]] || die "router name $1: not a host name or an IP address"
       NAMES+=("$1"); shift ;;
  esac
done
command -v openssl >/dev/null || die "openssl not found"
[[ -e $OUT && ! -d $OUT ]] && die "$OUT: exists and is not a directory"
mkdir -p "$OUT"
umask 077  # private keys readable by their owner only
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

say() { printf '%-5s %s\n' "$1" "$2"; }

# EC P-256: accepted by rustls (Zenoh's TLS) and much faster to make than RSA.
new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

ca_fresh=0
if [[ -s $OUT/ca.key && -s $OUT/ca.pem ]]; then
  say kept "$OUT/ca.pem"
else
  new_key "$OUT/ca.key"
  openssl req -x509 -new -key "$OUT/ca.key" -sha256 -days $((DAYS * 2)) -subj "/CN=harpia-ca" \
    -addext "basicConstraints=critical,CA:TRUE,pathlen:0" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" -out "$OUT/ca.pem" 2>/dev/null
  say made "$OUT/ca.pem"
  ca_fresh=1
fi

# Is LEAF (PEM) signed by this CA, not expired, and does it name every wanted SAN entry?
leaf_ok() {
  local pem=$1; shift
  [[ $ca_fresh -eq 0 && -s $pem && -s ${pem%.pem}.key ]] || return 1
  openssl verify -CAfile "$OUT/ca.pem" "$pem" >/dev/null 2>&1 || return 1
  local san
  # one entry a line ("IP Address:1.2.3.4", "DNS:name"), so that a wanted name matches exactly
  san=$(openssl x509 -in "$pem" -noout -ext subjectAltName 2>/dev/null | tail -n +2 | tr ',' '\n' \
    | sed 's/^ *//') || return 1
  local want
  for want in "$@"; do
    grep -qxF -- "$want" <<<"$san" || return 1
  done
}

# issue NAME CN EKU SAN-ENTRY... : key + certificate signed by the CA.
issue() {
  local name=$1 cn=$2 eku=$3; shift 3
  local san
  san=$(IFS=,; echo "$*")
  new_key "$OUT/$name.key"
  openssl req -new -key "$OUT/$name.key" -subj "/CN=$cn" -out "$TMP/$name.csr" 2>/dev/null
  printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=%s\nsubjectAltName=%s\n' \
    "$eku" "$san" >"$TMP/$name.ext"
  openssl x509 -req -in "$TMP/$name.csr" -CA "$OUT/ca.pem" -CAkey "$OUT/ca.key" -CAcreateserial \
    -CAserial "$TMP/ca.srl" -sha256 -days "$DAYS" -extfile "$TMP/$name.ext" -out "$OUT/$name.pem" 2>/dev/null
  say made "$OUT/$name.pem"
}

# The router also authenticates as a client (clientAuth) when it connects to another site's router.
router_san=("IP:127.0.0.1" "DNS:localhost")
for n in "${NAMES[@]}"; do
  if [[ $n =~ ^[0-9.]+$ || $n == *:* ]]; then router_san+=("IP:$n"); else router_san+=("DNS:$n"); fi
done
want=()
for e in "${router_san[@]}"; do
  # openssl prints "IP Address:1.2.3.4" and "DNS:name"
  if [[ $e == IP:* ]]; then want+=("IP Address:${e#IP:}"); else want+=("$e"); fi
done
if leaf_ok "$OUT/router.pem" "${want[@]}"; then
  say kept "$OUT/router.pem"
else
  issue router router "serverAuth,clientAuth" "${router_san[@]}"
fi

declare -A seen=()
for c in "${CLIENTS[@]}"; do
  [[ -n ${seen[$c]:-} ]] && continue
  seen[$c]=1
  if leaf_ok "$OUT/$c.pem" "DNS:$c"; then
    say kept "$OUT/$c.pem"
  else
    issue "$c" "$c" clientAuth "DNS:$c"
  fi
done
