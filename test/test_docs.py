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


README = ROOT / 'README.md'
README_MAX_LINES = 300
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')


def _prose(text):
    """Return ``text`` without fenced code blocks and inline code spans."""
    text = re.sub(r'^```.*?^```', '', text, flags=re.MULTILINE | re.DOTALL)
    return re.sub(r'`[^`\n]*`', '', text)


def anchors(text):
    """
    Return the anchors GitHub gives the headings of a markdown text.

    Lowercase, punctuation removed (letters, digits, spaces, '-' and '_' stay), spaces to
    '-'; a repeated anchor gets '-1', '-2', ... as on GitHub; ``<a id="x">`` gives ``x``.
    """
    text = re.sub(r'^```.*?^```', '', text, flags=re.MULTILINE | re.DOTALL)
    seen = {}
    out = set()
    for heading in re.findall(r'^#{1,6}\s+(.+?)\s*#*\s*$', text, re.MULTILINE):
        slug = re.sub(r'[^\w\- ]', '', heading.lower()).replace(' ', '-')
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        out.add(slug if count == 0 else f'{slug}-{count}')
    return out | set(re.findall(r'<a (?:id|name)="([^"]+)"', text))


def _markdown_files():
    return [README] + sorted((ROOT / 'docs').glob('*.md'))


def broken_links(path):
    """Return the relative links and anchors of a markdown file that do not resolve."""
    broken = []
    for target in LINK.findall(_prose(path.read_text())):
        if re.match(r'[a-z][a-z0-9+.-]*:', target):
            continue
        file_part, _, anchor = target.partition('#')
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            broken.append(target)
        elif anchor and linked.suffix == '.md' and anchor not in anchors(linked.read_text()):
            broken.append(target)
    return broken


def test_anchor_rules():
    """Check the anchors on headings like ours, and a link checker that can fail."""
    text = ("# Reading report.md\n## 7. Sensing (off by default: the paper's plant)\n"
            '## `make demo` on 2 joints\n## The ros2_control file\n## Measured\n### Measured\n'
            '```sh\n# not a heading\n```\n<a id="soak"></a>\n')
    assert anchors(text) == {'reading-reportmd', '7-sensing-off-by-default-the-papers-plant',
                             'make-demo-on-2-joints', 'the-ros2_control-file', 'measured',
                             'measured-1', 'soak'}


def test_broken_links_found(tmp_path):
    """Check that a missing file, a missing anchor and a good link are told apart."""
    (tmp_path / 'a.md').write_text('# Top\n[ok](#top) [ok](b.md#there) [bad](#nowhere)\n'
                                   '[bad](c.md) [web](https://example.com/x) `[code](d.md)`\n')
    (tmp_path / 'b.md').write_text('## There\n')
    assert broken_links(tmp_path / 'a.md') == ['#nowhere', 'c.md']


def test_links_resolve():
    """Check every relative link and anchor of README.md and docs/*.md resolves."""
    broken = {str(p.relative_to(ROOT)): broken_links(p) for p in _markdown_files()}
    assert not {name: links for name, links in broken.items() if links}


def test_readme_length():
    """Check README.md fits on a few screens."""
    lines = len(README.read_text().splitlines())
    assert lines <= README_MAX_LINES, f'README.md has {lines} lines'


README_SECTIONS = ['Quick start', 'A two-minute try', 'The main job: `make demo`',
                   'Your own robot', 'Deploy the gains', 'ROS usage', 'Where to read more']


def test_readme_order():
    """Check README.md's sections in the newcomer's order, a picture from a run first."""
    text = README.read_text()
    assert re.findall(r'^## (.+)$', text, re.MULTILINE) == README_SECTIONS
    first = text.split('\n## ')[0]
    assert re.search(r'!\[[^\]]+\]\(docs/images/[^)]+\.png\)', first)
    assert '`make demo`' in first and '`make test`' in text.split('\n## ')[1]
