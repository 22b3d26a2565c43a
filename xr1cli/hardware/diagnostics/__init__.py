"""Watching hardware work: ``sniffer`` (a third node on a bus: the host's frames and the stop/resume and
disable/enable order checked on them) and the randomised fault campaign (``campaign``, its fault kinds in
``campaign_faults``, its records in ``campaign_records``)."""
