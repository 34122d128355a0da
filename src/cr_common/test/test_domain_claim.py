"""cr_common.processes.claim_domain_id: a claim lasts until the process ends, even when the
caller drops the lock file it returns (a benchmark that did shared its domain with a study).
"""
import gc
import os

from cr_common.processes import claim_domain_id


def test_a_dropped_claim_still_holds_its_domain(tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', os.environ.get('ROS_DOMAIN_ID', '0'))
    monkeypatch.delenv('CR_ROS_DOMAIN_ID', raising=False)
    first = claim_domain_id(first=1, last=3, lock_dir=str(tmp_path))[0]
    gc.collect()                     # the caller kept nothing of it
    second, lock = claim_domain_id(first=1, last=3, lock_dir=str(tmp_path))
    assert second != first
    lock.close()                     # closing the lock ends the claim
    assert claim_domain_id(first=1, last=3, lock_dir=str(tmp_path))[0] == second
