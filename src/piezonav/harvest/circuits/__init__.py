"""Between the patch and what it powers: the circuits' textbook optima, their time-domain simulation along an RPM
history (arm or frame), and the §6.5 deployment chain over a flight."""
