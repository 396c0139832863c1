"""Audit the installed environment for known vulnerabilities (scripts/test.sh runs it in .venv).

pip-audit is the audit: it asks PyPI's per-release JSON (`/pypi/NAME/VERSION/json`) about every
installed distribution. Where it could not audit one (it reports "skipped", and exits 0 all the same),
this falls back to PyPI's project JSON (`/pypi/NAME/json`), whose `vulnerabilities` field is PyPI's
OSV-sourced list for the project's latest release: authoritative for an installed version that is
the latest, silent about older ones. A skipped package whose installed version is not the latest is
therefore reported as NOT audited, by name.

Exit status: 1 if a known vulnerability was found; 2 if no source could be reached (nothing audited,
or a lookup failed); 3 if some package stayed unaudited and SARPLAN_AUDIT_STRICT=1; else 0.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

from packaging.utils import canonicalize_name
from packaging.version import Version

PROJECT_JSON = "https://pypi.org/pypi/{name}/json"


@dataclass
class Finding:
    name: str
    version: str
    ids: list[str]
    fixed_in: list[str]
    source: str


@dataclass
class Report:
    findings: list[Finding] = field(default_factory=list)
    by_pip_audit: int = 0
    by_latest: int = 0
    not_audited: list[str] = field(default_factory=list)


def out(line: str) -> None:
    sys.stdout.write(line + "\n")


def run_pip_audit() -> list[dict[str, Any]]:
    """pip-audit over this interpreter's environment, without the editable project itself."""
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip_audit",
            "--local",
            "--skip-editable",
            "--format",
            "json",
            "--progress-spinner",
            "off",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode not in (0, 1) or not done.stdout.strip():
        sys.stderr.write(done.stderr)
        raise SystemExit(f"audit: pip-audit failed (exit {done.returncode}); no audit was made")
    dependencies: list[dict[str, Any]] = json.loads(done.stdout)["dependencies"]
    return dependencies


def latest_release(name: str) -> tuple[str, list[dict[str, Any]]] | None:
    """The project's latest version on PyPI and the vulnerabilities PyPI lists for it (None: not on PyPI)."""
    try:
        with urllib.request.urlopen(PROJECT_JSON.format(name=name), timeout=60) as response:
            project = json.load(response)
    except urllib.error.HTTPError as error:
        if error.code == 404:
            return None
        raise
    return project["info"]["version"], project.get("vulnerabilities") or []


def editable(dist: metadata.Distribution) -> bool:
    """Installed from a working tree (the project itself), so not a dependency to audit."""
    direct_url = json.loads(dist.read_text("direct_url.json") or "{}")
    return bool(direct_url.get("dir_info", {}).get("editable"))


def audit() -> Report:
    report = Report()
    dists = list(metadata.distributions())
    installed = {canonicalize_name(d.metadata["Name"]): d.version for d in dists}
    own = {canonicalize_name(d.metadata["Name"]) for d in dists if editable(d)}
    skipped: list[str] = []
    for dependency in run_pip_audit():
        name = canonicalize_name(dependency["name"])
        if name in own:
            continue
        if "skip_reason" in dependency:
            skipped.append(name)
            continue
        report.by_pip_audit += 1
        for vuln in dependency["vulns"]:
            report.findings.append(
                Finding(
                    name,
                    dependency["version"],
                    [vuln["id"], *vuln.get("aliases", [])],
                    vuln.get("fix_versions", []),
                    "pip-audit",
                )
            )
    with ThreadPoolExecutor(max_workers=8) as pool:
        try:
            latest = dict(zip(skipped, pool.map(latest_release, skipped), strict=True))
        except (urllib.error.URLError, OSError, ValueError, KeyError) as error:
            message = f"audit: PyPI's project JSON could not be read ({error}); no audit was made"
            raise SystemExit(message) from error
    for name in skipped:
        release = latest[name]
        if release is None:
            report.not_audited.append(f"{name} {installed.get(name, '?')} (not on PyPI)")
            continue
        version, vulns = release
        if name not in installed or Version(installed[name]) != Version(version):
            report.not_audited.append(f"{name} {installed.get(name, '?')} (latest {version})")
            continue
        report.by_latest += 1
        seen: set[str] = set()
        for vuln in vulns:
            # PyPI lists one advisory once per database (PYSEC, GHSA): one finding for all its names.
            if vuln.get("withdrawn") or vuln["id"] in seen:
                continue
            seen.update([vuln["id"], *vuln.get("aliases", [])])
            report.findings.append(
                Finding(
                    name,
                    version,
                    [vuln["id"], *vuln.get("aliases", [])],
                    vuln.get("fixed_in", []),
                    "PyPI latest-release data",
                )
            )
    return report


def main() -> int:
    report = audit()
    audited = report.by_pip_audit + report.by_latest
    out(
        f"audit: {audited} packages audited ({report.by_pip_audit} by pip-audit, {report.by_latest} by "
        f"PyPI's latest-release data), {len(report.not_audited)} not audited, "
        f"{len(report.findings)} known vulnerabilities"
    )
    for finding in report.findings:
        fixed = ", ".join(finding.fixed_in) or "no fixed release"
        out(
            f"  VULNERABLE {finding.name} {finding.version}: {' '.join(finding.ids)} (fixed in: {fixed}) "
            f"[{finding.source}]"
        )
    if report.not_audited:
        out(
            "  NOT AUDITED (pip-audit could not reach a per-release source, and the pinned version is not "
            "PyPI's latest; `bash scripts/lock.sh --upgrade` moves the pins): "
            + ", ".join(report.not_audited)
        )
    if report.findings:
        return 1
    if audited == 0:
        out("audit: FAILED, no vulnerability source answered for any package")
        return 2
    if report.not_audited and os.environ.get("SARPLAN_AUDIT_STRICT") == "1":
        out("audit: FAILED, SARPLAN_AUDIT_STRICT=1 and some packages were not audited")
        return 3
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
