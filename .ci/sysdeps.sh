#!/usr/bin/env bash
# Debian packages geosense uses: real fonts for the simulator's signs, Tesseract (eng+deu) as the
# alternative OCR engine, plus rus/kor/tha/hin data for the script re-reading (signs/scripts.py),
# and chattr (e2fsprogs), with which the tests make a folder read-only even for root,
# and Chromium for the map page's browser tests (tests/serve, driven by Playwright).
# Idempotent; only acts when something is missing.
set -euo pipefail
pkgs=(fonts-dejavu-core fonts-dejavu-extra fonts-liberation2 fonts-freefont-ttf fonts-noto-core tesseract-ocr tesseract-ocr-eng tesseract-ocr-deu tesseract-ocr-rus tesseract-ocr-kor tesseract-ocr-tha tesseract-ocr-hin e2fsprogs chromium)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
  echo "installing system packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "note: missing system packages (${missing[*]}); install them with apt for fonts and Tesseract" >&2
fi
