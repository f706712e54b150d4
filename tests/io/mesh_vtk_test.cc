// Our exports opened by a second, independent reader (issue 2 "Done when"): VTK's vtkOBJReader,
// vtkPLYReader and vtkSTLReader must see the same vertices, faces (with winding) and texture
// coordinates. VTK is kept to this one test file (slow headers).
#include <gtest/gtest.h>

#include <vtkCellArray.h>
#include <vtkDataArray.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkOBJReader.h>
#include <vtkPLYReader.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSTLReader.h>

#include "../test_util.h"
#include "lasersnap/io/mesh_io.h"
#include "mesh_test_util.h"

namespace lasersnap {
namespace {

// Points identical (float coordinates are written so that they read back exactly) and every
// polygon a triangle with the mesh's vertex order.
void ExpectSameGeometry(vtkPolyData* poly, const Mesh& mesh) {
  ASSERT_NE(poly, nullptr);
  ASSERT_EQ(poly->GetNumberOfPoints(), static_cast<vtkIdType>(mesh.NumVertices()));
  for (vtkIdType i = 0; i < poly->GetNumberOfPoints(); ++i) {
    double p[3];
    poly->GetPoint(i, p);
    for (int k = 0; k < 3; ++k) ASSERT_EQ(static_cast<float>(p[k]), mesh.vertices_mm[i][k]) << i;
  }
  ASSERT_EQ(poly->GetNumberOfPolys(), static_cast<vtkIdType>(mesh.NumFaces()));
  vtkCellArray* polys = poly->GetPolys();
  vtkNew<vtkIdList> ids;
  for (vtkIdType f = 0; f < polys->GetNumberOfCells(); ++f) {
    polys->GetCellAtId(f, ids);
    ASSERT_EQ(ids->GetNumberOfIds(), 3);
    for (int k = 0; k < 3; ++k) ASSERT_EQ(ids->GetId(k), mesh.faces[f][k]) << "face " << f;
  }
}

TEST(MeshVtk, ObjOpensInVtkWithSameTexcoords) {
  test::ScratchDir dir("vtk_obj");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteMesh(mesh, dir / "scan.obj");
  vtkNew<vtkOBJReader> reader;
  reader->SetFileName((dir / "scan.obj").c_str());
  reader->Update();
  vtkPolyData* poly = reader->GetOutput();
  ExpectSameGeometry(poly, mesh);
  vtkDataArray* tcoords = poly->GetPointData()->GetTCoords();
  ASSERT_NE(tcoords, nullptr);
  ASSERT_EQ(tcoords->GetNumberOfTuples(), static_cast<vtkIdType>(mesh.NumVertices()));
  ASSERT_EQ(tcoords->GetNumberOfComponents(), 2);
  for (vtkIdType i = 0; i < tcoords->GetNumberOfTuples(); ++i) {
    EXPECT_EQ(static_cast<float>(tcoords->GetComponent(i, 0)), mesh.texcoords_st[i][0]) << i;
    EXPECT_EQ(static_cast<float>(tcoords->GetComponent(i, 1)), mesh.texcoords_st[i][1]) << i;
  }
}

TEST(MeshVtk, PlyOpensInVtkWithSameColoursAndNormals) {
  test::ScratchDir dir("vtk_ply");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteMesh(mesh, dir / "scan.ply");
  vtkNew<vtkPLYReader> reader;
  reader->SetFileName((dir / "scan.ply").c_str());
  reader->Update();
  vtkPolyData* poly = reader->GetOutput();
  ExpectSameGeometry(poly, mesh);
  vtkDataArray* rgb = poly->GetPointData()->GetScalars();
  ASSERT_NE(rgb, nullptr);
  ASSERT_EQ(rgb->GetNumberOfComponents(), 3);
  vtkDataArray* normals = poly->GetPointData()->GetNormals();
  ASSERT_NE(normals, nullptr);
  for (vtkIdType i = 0; i < poly->GetNumberOfPoints(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(rgb->GetComponent(i, k), mesh.colors_rgb[i][k]) << i;
      EXPECT_EQ(static_cast<float>(normals->GetComponent(i, k)), mesh.normals[i][k]) << i;
    }
  }
  // VTK 9.1 looks for texture coordinates named u/v or texture_u/texture_v only; SPEC 5 names
  // them s/t, so VTK does not see them (our reader does: mesh_io_test PlyRoundTripEveryAttribute).
}

TEST(MeshVtk, PointsOnlyPlyOpensInVtk) {
  test::ScratchDir dir("vtk_points");
  Mesh mesh = test::MakeTexturedGridMesh();
  MeshWriteOptions options;
  options.points_only = true;
  WriteMesh(mesh, dir / "points.ply", options);
  vtkNew<vtkPLYReader> reader;
  reader->SetFileName((dir / "points.ply").c_str());
  reader->Update();
  mesh.faces.clear();
  ExpectSameGeometry(reader->GetOutput(), mesh);
}

TEST(MeshVtk, StlOpensInVtk) {
  test::ScratchDir dir("vtk_stl");
  const Mesh mesh = test::MakeTexturedGridMesh();
  WriteMesh(mesh, dir / "print.stl");
  // Merging on (VTK's default): the shared vertices of the grid are found again.
  vtkNew<vtkSTLReader> merged;
  merged->SetFileName((dir / "print.stl").c_str());
  merged->Update();
  EXPECT_EQ(merged->GetOutput()->GetNumberOfPoints(), static_cast<vtkIdType>(mesh.NumVertices()));
  EXPECT_EQ(merged->GetOutput()->GetNumberOfPolys(), static_cast<vtkIdType>(mesh.NumFaces()));
  // Corner by corner, in the winding of the mesh.
  vtkPolyData* poly = merged->GetOutput();
  vtkNew<vtkIdList> ids;
  for (vtkIdType f = 0; f < poly->GetNumberOfPolys(); ++f) {
    poly->GetPolys()->GetCellAtId(f, ids);
    ASSERT_EQ(ids->GetNumberOfIds(), 3);
    for (int k = 0; k < 3; ++k) {
      double p[3];
      poly->GetPoint(ids->GetId(k), p);
      const cv::Vec3f& expected = mesh.vertices_mm[mesh.faces[f][k]];
      for (int c = 0; c < 3; ++c) ASSERT_EQ(static_cast<float>(p[c]), expected[c]) << f << " " << k;
    }
  }
}

}  // namespace
}  // namespace lasersnap
