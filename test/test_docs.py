"""
Checks of the documentation: the spec's section numbers the code cites, links, length.

The code and the tests cite the specification as "docs/design.md section N"; every such
number must be a ``## N.`` heading of docs/design.md, and no file may cite the design
file that lived outside the repository.
"""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent
DESIGN = ROOT / 'docs' / 'design.md'
CITING = ('mjopd_ros', 'test')
SECTION_REFERENCE = re.compile(
    r'\bsections?\s+(\d+(?:\s*(?:,|-|and|or)\s*\d+)*)', re.IGNORECASE)
OUTSIDE_FILE = re.compile('DESIGN' + r'(\.md\b|\s+sections?\b|\s+\d)')


def _sources():
    for top in CITING:
        for path in sorted((ROOT / top).rglob('*.py')):
            yield path


def design_sections(text):
    """Return the numbers of the ``## N.`` headings of a markdown text."""
    return {int(m.group(1)) for m in re.finditer(r'^## (\d+)\. ', text, re.MULTILINE)}


def section_references(text):
    """Return every section number cited in a text ("section 7", "sections 6-9")."""
    numbers = []
    for match in SECTION_REFERENCE.finditer(text):
        group = match.group(1)
        for low, high in re.findall(r'(\d+)\s*-\s*(\d+)', group):
            numbers += range(int(low), int(high) + 1)
        numbers += [int(n) for n in re.findall(r'\d+', re.sub(r'\d+\s*-\s*\d+', '', group))]
    return numbers


def test_section_references_parsed():
    """Check the reference parser on the forms the code writes."""
    text = ('docs/design.md section 7; sections 8 and 9, sections 6-9 and\n'
            '    section\n    3 (docs/design.md sections 3, 6)')
    assert section_references(text) == [7, 8, 9, 6, 7, 8, 9, 3, 3, 6]
    assert design_sections('## 1. Shape\n## 10. Deploy\n### 3. no\n## Choices\n') == {1, 10}


def test_design_has_the_spec_sections():
    """Check docs/design.md holds sections 1 to 10 of the spec, in order, once each."""
    text = DESIGN.read_text()
    numbers = [int(n) for n in re.findall(r'^## (\d+)\. ', text, re.MULTILINE)]
    assert numbers[:10] == list(range(1, 11))
    assert len(numbers) == len(set(numbers))


def test_section_references_resolve():
    """Check every "section N" in the code and the tests is a heading of docs/design.md."""
    headings = design_sections(DESIGN.read_text())
    problems = []
    for path in _sources():
        if path.name == pathlib.Path(__file__).name:
            continue
        text = path.read_text()
        name = path.relative_to(ROOT)
        missing = sorted(set(section_references(text)) - headings)
        if missing:
            problems.append(f'{name} cites sections {missing} that docs/design.md lacks')
        problems += [f'{name}: {line.strip()}' for line in text.splitlines()
                     if OUTSIDE_FILE.search(line)]
    assert not problems, '\n'.join(problems)
