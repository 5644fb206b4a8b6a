"""What a standalone FMU says about itself: ``documentation/standalone.txt`` for people (what
was bundled, what the target needs: glibc at least the newest ``GLIBC_2.x`` symbol version the
bundled binaries use, and libstdc++, which pythonfmu's own binary links), and
``resources/ckc_standalone.json`` the same for programs (and the up-to-date check); the licence
texts go in ``documentation/licenses/`` (:mod:`.licenses`)."""
from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Optional

from .. import nativehost
from .interpreter import version

RECORD = "documentation/standalone.txt"
LICENSES = "documentation/licenses/"
INFO = "resources/ckc_standalone.json"


def read_info(fmu: Path) -> Optional[dict]:
    """The standalone record of an FMU (None when it is not a standalone build)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(INFO))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def is_standalone(fmu: Path) -> bool:
    return read_info(fmu) is not None


def record_text(r: dict, flavour: nativehost.Flavour) -> str:
    req = r["requires"]
    cxx = f", libstdc++ with GLIBCXX_{req['glibcxx']}" if req.get("glibcxx") else ""
    return (f"A standalone FMU: it carries the Python runtime its code needs.\n\n"
            f"binaries/{flavour.platform}/{r['model_identifier']}.so is a loader shim built by ckc-fmu; "
            f"{flavour.library}'s binary\nis {r['model_identifier']}{nativehost.REAL_SUFFIX} beside it. In a "
            f"host that is not a Python process the shim starts\nthe FMU's own CPython {r['python']} from "
            f"{r['runtime']}/ (isolated: that folder's modules only,\nno PYTHONPATH/PYTHONHOME, no user site, "
            f"no site-packages). In a Python {version()} host the\nhost's interpreter runs the FMU's code; a host "
            f"running another Python version is refused\nat instantiation with a message naming both.\n\n"
            f"The target machine needs: Linux x86_64, glibc {req['glibc']} or newer{cxx}\n"
            f"(built on {r['build_machine']['libc'] or 'an unknown C library'}).\n\n"
            f"Bundled:\n"
            f"  {r['runtime']}/{r['libpython']} (stripped)\n"
            f"  {r['runtime']}/{r['stdlib_zip']}: {len(r['stdlib_modules'])} standard-library modules, compiled\n"
            f"  extension modules: {', '.join(r['extension_modules']) or 'none'}\n"
            f"  shared libraries: {', '.join(r['shared_libraries']) or 'none'}\n"
            + "".join(f"  not bundled: {top}, imported only inside functions of {', '.join(by)} that the FMU\n"
                      f"    does not call while it simulates (calling one would raise ImportError)\n"
                      for top, by in r["not_bundled_lazy_imports"].items())
            + "\n"
            f"Licences (documentation/licenses/): {', '.join(r['licenses'])}. The extension modules\n"
            f"that embed third-party code (pyexpat: expat; _decimal: libmpdec; the hash modules: HACL*)\n"
            f"are under the terms CPython distributes them with (its documentation, \"History and License\").\n")
