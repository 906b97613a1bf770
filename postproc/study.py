"""Values the reference study (waste-rock-dem-paper.txt) reports, for comparison in results and figures."""

#: segregation test, section 3.3 and Figure 11: D50 (mm) of the top (S1) and bottom (S3) sections
SEGREGATION_D50_MM = {"lab": {"S1": 26.3, "S3": 59.0}, "simulated": {"S1": 23.7, "S3": 50.3}}
#: section 3.3 and 4: percent increase from S1 to S3 (lab; the study's simulation: D30 +41%, D50 +113%)
SEGREGATION_INCREASE_PERCENT = {"lab": {"D30": 34.0, "D50": 124.0}, "simulated": {"D30": 41.0, "D50": 113.0}}
#: section 3.3: simulated and lab D30 differ by less than this in each layer (mm)
SEGREGATION_D30_AGREEMENT_MM = 3.0
#: Table 2: lab repose angle (deg) by maximum particle size (mm)
REPOSE_LAB_DEG = {19: 23.1, 25: 23.4, 38: 24.0}
