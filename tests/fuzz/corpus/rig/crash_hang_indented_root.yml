%L:1'x
   rows: ML:1.0
'--
- 1
- [ 23
   cols:%%YA---ML:1.0Y
---
- 1
- [ 2, { : 1}
 1} 319.5,r'tion_coeffic]
   step_deg: 0.7
