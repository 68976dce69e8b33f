"""Generated documentation pages match the code they are generated from."""

import pytest

from firmware import dpm_map as dm
from harness.docgen import DOCS, PAGES


@pytest.mark.parametrize("name", sorted(PAGES))
def test_generated_page_is_current(name):
    assert (DOCS / name).read_text(encoding="utf-8") == PAGES[name](), \
        f"docs/{name} is stale: run python -m harness.docgen"


def test_dpm_map_entries_do_not_overlap_and_fit():
    used: set[int] = set()
    for addr, n, name, _writer, _meaning in dm.MAP:
        words = set(range(addr, addr + n))
        assert not words & used, name
        used |= words
        assert addr + n <= dm.DPM_WORDS
    # The force block the PC reads is exactly the SP's block plus its trailing counter copy.
    assert set(range(dm.FORCE_SEQ, dm.FORCE_SEQ + dm.FORCE_READ_LEN)) <= used
